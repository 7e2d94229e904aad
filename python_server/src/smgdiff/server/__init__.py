"""The inference server and its wire protocol: codec and messages (protocol), recordings,
test vectors, the pyzmq server and a Python client."""
