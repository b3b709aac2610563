"""The Recorder protocol and the small sinks that need no I/O library."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from types import TracebackType
from typing import Protocol, Self, TypeVar, runtime_checkable

from oatrace.trace._messages import Message, RunMeta

M = TypeVar("M")


@runtime_checkable
class Recorder(Protocol):
    """A sink of typed messages with an explicit lifecycle.

    ``open(meta)`` once, ``write(msg)`` in simulated-time order (static messages
    first), ``close()`` once — also when the run raises (use it as a context
    manager). After close, the output is complete and readable.
    """

    def open(self, meta: RunMeta) -> None: ...

    def write(self, msg: Message) -> None: ...

    def close(self) -> None: ...

    def __enter__(self) -> Recorder: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


class RecorderBase:
    """Context-manager plumbing shared by the sinks: ``with sink: ...`` closes it."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError


class MemoryRecorder(RecorderBase):
    """Keeps every message in a list; for tests and for in-process analysis."""

    def __init__(self) -> None:
        self.meta: RunMeta | None = None
        self.messages: list[Message] = []
        self.closed = False

    def open(self, meta: RunMeta) -> None:
        self.meta = meta

    def write(self, msg: Message) -> None:
        if self.closed:
            raise RuntimeError("write after close")
        self.messages.append(msg)

    def close(self) -> None:
        self.closed = True

    def of_type(self, cls: type[M]) -> list[M]:
        """The messages that are instances of ``cls``, in write order."""
        return [x for x in self.messages if isinstance(x, cls)]


class FanoutRecorder(RecorderBase):
    """Forwards every message to several sinks; closes all of them, even if one fails."""

    def __init__(self, sinks: Sequence[Recorder]) -> None:
        self.sinks = list(sinks)

    def open(self, meta: RunMeta) -> None:
        for s in self.sinks:
            s.open(meta)

    def write(self, msg: Message) -> None:
        for s in self.sinks:
            s.write(msg)

    def close(self) -> None:
        errors: list[BaseException] = []
        for s in self.sinks:
            try:
                s.close()
            except BaseException as e:  # close every sink, re-raise after
                errors.append(e)
        if errors:
            raise errors[0]


def replay(messages: Iterable[Message], meta: RunMeta, sink: Recorder) -> None:
    """Feed recorded messages into a sink (e.g. MCAP -> rerun for ``oatrace view``)."""
    with sink:
        sink.open(meta)
        for msg in messages:
            sink.write(msg)
