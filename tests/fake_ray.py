"""A stand-in, in this process, for the few ``ray`` calls ``zeroplay.learn.ray_actors`` makes, with
faults to order: call N of an actor method raises a given exception (as ``ray.get`` of its
result would), or never returns (a hung actor). The exceptions are Ray's own."""

from __future__ import annotations

import time

import ray.exceptions

HANG = "hang"


class Ref:
    """An object reference: a value, an exception to raise, or nothing ever (HANG)."""

    def __init__(self, value=None, error: BaseException | None = None, ready: bool = True):
        self.value, self.error, self.ready = value, error, ready


class FakeRay:
    exceptions = ray.exceptions

    def __init__(self, faults: dict[int, BaseException | str] | None = None):
        self.faults = faults or {}  # play call number (from 1) -> an exception or HANG
        self.plays = 0
        self.killed: list[FakeHandle] = []

    def is_initialized(self) -> bool:
        return True

    def cluster_resources(self) -> dict:
        return {"CPU": 2.0}

    def remote(self, **options):
        return lambda cls: FakeActorClass(self, cls)

    def put(self, value) -> Ref:
        return Ref(value)

    def wait(self, refs: list[Ref], num_returns: int = 1, timeout: float | None = None):
        ready = [ref for ref in refs if ref.ready][:num_returns]
        if not ready:
            time.sleep(min(timeout or 0.05, 0.05))
        return ready, [ref for ref in refs if ref not in ready]

    def get(self, ref: Ref):
        assert ref.ready, "ray.get of a result that never comes would block for ever"
        if ref.error is not None:
            raise ref.error
        return ref.value

    def kill(self, handle: FakeHandle, no_restart: bool = True) -> None:
        self.killed.append(handle)

    def shutdown(self) -> None:
        pass


class FakeActorClass:
    def __init__(self, fake: FakeRay, cls):
        self.fake, self.cls = fake, cls

    def remote(self, *args) -> FakeHandle:
        return FakeHandle(self.fake, self.cls(*args))


class FakeHandle:
    def __init__(self, fake: FakeRay, instance):
        self.play = _Method(fake, instance.play, counted=True)
        self.pid = _Method(fake, instance.pid, counted=False)


class _Method:
    def __init__(self, fake: FakeRay, method, counted: bool):
        self.fake, self.method, self.counted = fake, method, counted

    def remote(self, *args) -> Ref:
        fault = None
        if self.counted:
            self.fake.plays += 1
            fault = self.fake.faults.get(self.fake.plays)
        if fault == HANG:
            return Ref(ready=False)
        if fault is not None:
            return Ref(error=fault)
        args = [arg.value if isinstance(arg, Ref) else arg for arg in args]
        return Ref(self.method(*args))
