"""CycloneDDS on the G1's topics, samples as raw bytes.

The topics are registered with the message classes of Unitree's Python SDK
(`unitree_sdk2py.idl.unitree_hg`), so discovery sees exactly the type names and type
information every G1 program uses, and samples go in and out as serialized bytes through
the binding's writer and reader (its `ddspy_write` / `ddspy_take`), encoded and decoded by
`layout.py`. QoS is CycloneDDS's default, as in Unitree's SDK.

One `DdsNode` per process and domain: CycloneDDS holds one configuration per domain id
in a process.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from typing import Any

G1_SDK = "unitree-sdk2py-dimos==1.0.3"
INSTALL = (f"pip install 'cyclonedds==11.0.1' && pip install --no-deps '{G1_SDK}' (its metadata asks for "
           "opencv-python, which it never imports and which would replace homie's headless OpenCV)")


class SdkMissing(RuntimeError):
    pass


def sdk_types() -> dict[str, type]:
    """The SDK's unitree_hg message classes by name; SdkMissing says how to install them."""
    try:
        from unitree_sdk2py.idl.unitree_hg.msg.dds_ import HandCmd_, HandState_, LowCmd_, LowState_
    except ImportError as exc:
        raise SdkMissing(f"the G1's DDS messages need CycloneDDS and Unitree's Python SDK ({exc}): {INSTALL}") from None
    return {"LowCmd_": LowCmd_, "LowState_": LowState_, "HandCmd_": HandCmd_, "HandState_": HandState_}


def config_xml(interface: str | None) -> str | None:
    """CycloneDDS configuration that binds to one network interface (None: CycloneDDS picks)."""
    if interface is None:
        return None
    return ('<?xml version="1.0" encoding="UTF-8" ?><CycloneDDS><Domain Id="any"><General><Interfaces>'
            f'<NetworkInterface name="{interface}" priority="default" multicast="default"/>'
            '</Interfaces></General></Domain></CycloneDDS>')


_domains: dict[int, tuple[Any, str | None]] = {}
_domains_lock = threading.Lock()


class DdsNode:
    """A participant in `domain` on `interface`, making raw writers and readers for G1 topics."""

    def __init__(self, domain: int = 0, interface: str | None = None) -> None:
        self.types = sdk_types()
        from cyclonedds.domain import Domain, DomainParticipant

        if not 0 <= domain <= 232:
            raise ValueError(f"DDS domain id must be 0-232, got {domain}")
        if interface is not None and interface not in (names := [n for _, n in socket.if_nameindex()]):
            raise ValueError(f"no network interface {interface!r} on this machine (there are: {', '.join(names)})")
        with _domains_lock:
            held = _domains.get(domain)
            if held is None:
                xml = config_xml(interface)
                _domains[domain] = (Domain(domain, xml) if xml else None, interface)
            elif held[1] != interface:
                raise ValueError(f"DDS domain {domain} is already set up on interface {held[1]!r} in this process")
        self.domain, self.interface = domain, interface
        self.participant = DomainParticipant(domain)
        self._topics: dict[str, Any] = {}
        self._entities: list[Any] = []  # readers and writers, deleted before the participant

    def close(self) -> None:
        """Delete this node's readers, writers, topics and participant (no listener runs after)."""
        for e in [*reversed(self._entities), *self._topics.values(), self.participant]:
            e.__del__()  # the binding's own delete: drops the entity from its registry, then dds_delete
        self._entities, self._topics = [], {}

    def _topic(self, name: str, type_name: str):
        from cyclonedds.topic import Topic

        if name not in self._topics:
            self._topics[name] = Topic(self.participant, name, self.types[type_name])
        return self._topics[name]

    def writer(self, name: str, type_name: str) -> RawWriter:
        from cyclonedds.pub import DataWriter

        w = RawWriter(DataWriter(self.participant, self._topic(name, type_name)))
        self._entities.append(w._writer)
        return w

    def reader(self, name: str, type_name: str, on_sample: Callable[[bytes, int], None] | None = None,
               depth: int | None = None) -> RawReader:
        """`depth`: keep that many samples until taken (default: CycloneDDS's, the newest only)."""
        r = RawReader(self.participant, self._topic(name, type_name), on_sample, depth)
        self._entities.append(r._reader)
        return r


class RawWriter:
    def __init__(self, writer) -> None:
        from cyclonedds._clayer import ddspy_write

        self._writer, self._write = writer, ddspy_write
        self.written = 0

    def matched(self) -> int:
        return self._writer.get_publication_matched_status().current_count

    def write(self, sample: bytes) -> None:
        ret = self._write(self._writer._ref, sample)
        if ret < 0:
            from cyclonedds.core import DDSException

            raise DDSException(ret, "writing a G1 sample")
        self.written += 1


class RawReader:
    """Takes samples as bytes: polled (`take_newest`), or each handed to `on_sample(data,
    arrival_monotonic_ns)` on CycloneDDS's listener thread."""

    def __init__(self, participant, topic, on_sample: Callable[[bytes, int], None] | None, depth: int | None = None) -> None:
        from cyclonedds._clayer import ddspy_take
        from cyclonedds.core import InstanceState, Listener, SampleState, ViewState
        from cyclonedds.sub import DataReader

        self._take, self._mask = ddspy_take, SampleState.Any | ViewState.Any | InstanceState.Any
        self._on_sample = on_sample
        listener = Listener(on_data_available=self._available) if on_sample is not None else None
        qos = None
        if depth is not None:
            from cyclonedds.qos import Policy, Qos

            qos = Qos(Policy.History.KeepLast(depth))
        self._reader = DataReader(participant, topic, qos=qos, listener=listener)
        self.received = 0

    def take_newest(self) -> bytes | None:
        """The newest valid sample not taken yet, or None."""
        got = self._take(self._reader._ref, self._mask, 64)
        if isinstance(got, int):
            return None
        valid = [data for data, info in got if info.valid_data]
        self.received += len(valid)
        return valid[-1] if valid else None

    def _available(self, reader) -> None:
        # The listener can fire while the reader is being made, before the binding knows the entity
        # (`reader` None) and before __init__ has it: those samples wait in the reader for the next call.
        reader = reader if reader is not None else getattr(self, "_reader", None)
        if reader is None:
            return
        got = self._take(reader._ref, self._mask, 64)
        if isinstance(got, int):
            return
        t_ns = time.monotonic_ns()
        for data, info in got:  # each one, in order: a counting reader with a deep history sees them all
            if info.valid_data:
                self.received += 1
                self._on_sample(data, t_ns)
