"""Turning player input into model conditions: control feel, wished paths, HFTE, controllers."""
