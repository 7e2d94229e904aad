"""Which process of how many this is (torchrun says so in RANK and WORLD_SIZE), the device it
trains on and the hardware a run records."""
import os
import platform
from dataclasses import dataclass

import torch
import torch.distributed as dist

from ..errors import UserError


@dataclass
class Distributed:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    enabled: bool = False

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def distributed_from_environment() -> Distributed:
    """What torchrun says about this process (not started by torchrun: one process)."""
    if "RANK" not in os.environ or "WORLD_SIZE" not in os.environ:
        return Distributed()
    return Distributed(int(os.environ["RANK"]), int(os.environ["WORLD_SIZE"]),
                       int(os.environ.get("LOCAL_RANK", 0)), enabled=True)


def choose_device(name: str, distributed: Distributed) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        if not torch.cuda.is_available():
            raise UserError("--device cuda, but torch sees no CUDA device here; use --device cpu or auto")
        return torch.device("cuda", distributed.local_rank)
    if name != "cpu":
        raise UserError(f"unknown --device {name!r}; use cpu, cuda or auto")
    return torch.device("cpu")


def hardware(device: torch.device, distributed: Distributed) -> str:
    parts = [platform.platform(), f"{os.cpu_count()} CPUs", f"{torch.get_num_threads()} torch threads"]
    if device.type == "cuda":
        parts.append(torch.cuda.get_device_name(device))
    if distributed.enabled:
        parts.append(f"{distributed.world_size} processes")
    return ", ".join(parts)


def join_processes(distributed: Distributed, device: torch.device) -> None:
    """Under torchrun: the process group (nccl on GPU, gloo on CPU); alone: nothing."""
    if distributed.enabled:
        if device.type == "cuda":
            torch.cuda.set_device(device)
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")


def leave_processes(distributed: Distributed) -> None:
    if distributed.enabled:
        dist.barrier()
        dist.destroy_process_group()
