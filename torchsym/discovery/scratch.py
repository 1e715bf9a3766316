"""Scratch tensors that the hot loops reuse from call to call (per thread), on the CPU.

A fresh tensor of a megabyte or so costs a page fault per 4 KiB page (glibc hands large blocks
back to the system when they are freed, and maps them again on the next request), and the sweep
makes about twenty such temporaries per chunk of pairs, in every call. Reusing the same buffers
keeps their pages mapped.

Rules for callers: a scratch tensor is valid until the next request under the same name in the
same thread, so it must never be returned, stored, or requested twice under one name while in
use. Buffers above :data:`KEEP_BYTES` are not kept (fresh tensors: at that size the faults are a
small share of the work); on other devices (the CUDA caching allocator already reuses memory)
every request is a fresh tensor. Buffers are made as plain tensors even when first requested
inside ``torch.inference_mode`` (paper mode's test runs there), so that calls outside it can
write into them. A thread that ran discovery holds some 10-25 MiB of them
(:func:`held_bytes`); :func:`release` hands its own back.
"""

from __future__ import annotations

import threading

import torch

__all__ = ["scratch", "ones", "arange", "held_bytes", "release", "KEEP_BYTES"]

KEEP_BYTES = 8 << 20

_local = threading.local()


def _kept() -> dict:
    kept = getattr(_local, "buffers", None)
    if kept is None:
        kept = _local.buffers = {}
    return kept


def held_bytes() -> int:
    """Bytes of scratch tensors this thread holds."""
    return sum(b.numel() * b.element_size() for b in _kept().values())


def release() -> None:
    """Drop this thread's scratch tensors (the next discovery call allocates them again)."""
    _kept().clear()


def _on_cpu(device) -> bool:
    return (device if isinstance(device, torch.device) else torch.device(device)).type == "cpu"


def scratch(name: str, size: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """An uninitialised 1-D tensor of ``size`` elements, reused across calls (see the module
    docstring for the rules)."""
    if size * dtype.itemsize > KEEP_BYTES or not _on_cpu(device):
        return torch.empty(size, dtype=dtype, device=device)
    kept = _kept()
    buf = kept.get((name, dtype))
    if buf is None or buf.numel() < size:
        with torch.inference_mode(False):  # a normal tensor even when asked for inside inference
            buf = kept[(name, dtype)] = torch.empty(size, dtype=dtype)  # mode: reused outside it
    return buf[:size]


def ones(size: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """A tensor of ``size`` ones (read-only: shared between callers)."""
    return _constant("ones", size, dtype, device, lambda n, dev: torch.ones(n, dtype=dtype, device=dev))


def arange(size: int, device: torch.device) -> torch.Tensor:
    """``torch.arange(size)`` (int64; read-only: shared between callers)."""
    return _constant("arange", size, torch.long, device, lambda n, dev: torch.arange(n, device=dev))


def _constant(name, size, dtype, device, make):
    most = KEEP_BYTES // dtype.itemsize
    if size > most or not _on_cpu(device):
        return make(size, device)
    kept = _kept()
    buf = kept.get((name, dtype))
    if buf is None or buf.numel() < size:  # grown by doubling: few rebuilds
        with torch.inference_mode(False):  # (see scratch)
            buf = kept[(name, dtype)] = make(min(most, max(size, 2 * (0 if buf is None else buf.numel()))), device)
    return buf[:size]
