"""Emulated I/O module with ESCON amplifiers behind it, served over Modbus or CANopen.

* :class:`AmplifierModel` — one ESCON 50/5: set value (analog volts or PWM
  duty) + enable level -> motor current, ready output, current-monitor
  voltage; fault injection (the amplifier disables itself and drops ready;
  the fault clears when enable goes low after :meth:`AmplifierModel.clear_fault`).
* :class:`EmulatedIOModule` — a process image (analog / digital in / out)
  wired to the amplifiers through a :class:`~footpad.drivers.io.ChannelMap`;
  the plant side sets limit switches and potentiometer voltages.
* :class:`ModbusIONode` — serves the module with an in-process pymodbus TCP
  server on 127.0.0.1 (ephemeral port by default; ``framer="rtu"`` for RTU
  framing over TCP) or a pymodbus RTU server on a serial device
  (``serial_port=``, e.g. a pty), using the layout of
  :mod:`footpad.drivers.io_modbus`.
* :class:`CanopenIONode` — a CiA 401 node (a ``canopen.LocalNode`` for SDO,
  plus the predefined PDOs, SYNC-driven TPDOs and a heartbeat producer) on a
  python-can bus, ``virtual`` by default.

Units as on the wires: volts, duty fractions, amperes.
"""

from __future__ import annotations

import asyncio
import math
import struct
import threading
from dataclasses import dataclass
from typing import Any, Mapping

from ..drivers.escon import AmplifierFault, EsconChannelConfig
from ..drivers.io import NONE, ChannelMap, MemoryIO
from ..drivers.io_canopen import (
    OD_ANALOG_IN,
    OD_ANALOG_OUT,
    OD_DEVICE_TYPE,
    OD_DIGITAL_IN,
    OD_DIGITAL_OUT,
    OD_HEARTBEAT_PRODUCER,
    OD_TPDO_COMM,
    PROFILE_GENERIC_IO,
    RPDO_COB,
    SYNC_COB,
    TPDO_COB,
    CanopenLayout,
    decode_analog,
    decode_digital,
    encode_analog,
    encode_digital,
)
from ..drivers.io_modbus import ModbusLayout
from ..errors import ProtocolError


# ------------------------------------------------------------------ amplifier


@dataclass
class AmplifierModel:
    """One emulated ESCON: instantaneous current loop (53.6 kHz is far above
    any host cycle), current limited to the configured range and peak."""

    config: EsconChannelConfig
    fault: AmplifierFault = AmplifierFault.NONE
    _clear_pending: bool = False
    current: float = 0.0  #: actual motor current [A]
    enabled: bool = False  #: the ESCON sees enable active

    @property
    def ready(self) -> bool:
        """The ready output: no fault."""
        return self.fault is AmplifierFault.NONE

    def inject_fault(self, fault: AmplifierFault) -> None:
        """The amplifier disables itself and clears ready."""
        self.fault = fault
        self.current = 0.0

    def clear_fault(self) -> None:
        """Fault cause removed: the fault clears on the next enable-low."""
        self._clear_pending = True

    def update(self, set_value: float, enable_level: bool) -> None:
        """Apply the inputs: ``set_value`` in V (analog) or duty (PWM)."""
        c = self.config
        self.enabled = enable_level if c.enable_active_high else not enable_level
        if self._clear_pending and not self.enabled:
            self.fault = AmplifierFault.NONE
            self._clear_pending = False
        if not self.ready or not self.enabled:
            self.current = 0.0
            return
        if c.set_value == "pwm":
            i = c.mapping.duty_to_current(set_value)
        else:
            i = c.mapping.voltage_to_current(set_value) if math.isfinite(set_value) else 0.0
        self.current = max(-c.limits.peak, min(c.limits.peak, i))

    def ready_level(self) -> bool:
        """Electrical level of the ready output (polarity applied)."""
        return self.ready if self.config.ready_active_high else not self.ready

    def monitor_volts(self) -> float:
        """Current-monitor output [V]."""
        return self.config.monitor.current_to_volts(self.current)


# ------------------------------------------------------------------ module


class EmulatedIOModule(MemoryIO):
    """A process image whose amplifier inputs follow its outputs.

    ``amplifiers`` maps a joint index to the ESCON config wired to it (the
    config's channels must match ``channels``).  Every output write
    re-evaluates the amplifiers, which drive their ready inputs and monitor
    inputs.  Thread-safe (the servers call it from their own threads)."""

    def __init__(self, channels: ChannelMap, amplifiers: Mapping[int, EsconChannelConfig],
                 n_analog_out: int = 8, n_digital_out: int = 8, n_analog_in: int = 8, n_digital_in: int = 8,
                 switch_active_high: bool = True) -> None:
        super().__init__(n_analog_out, n_digital_out, n_analog_in, n_digital_in)
        self.channels = channels
        self.amplifiers = {j: AmplifierModel(cfg) for j, cfg in amplifiers.items()}
        self.switch_active_high = switch_active_high
        self._update()

    def _update(self) -> None:
        analog: dict[int, float] = {}
        digital: dict[int, bool] = {}
        for amp in self.amplifiers.values():
            c = amp.config
            sv = self.pwm[c.set_value_channel] if c.set_value == "pwm" else self.ao[c.set_value_channel]
            amp.update(sv, self.do[c.enable_channel])
            if c.ready_channel >= 0:
                digital[c.ready_channel] = amp.ready_level()
            if c.monitor_channel >= 0:
                analog[c.monitor_channel] = amp.monitor_volts()
        for ch, v in analog.items():
            self.ai[ch] = v
        for ch, b in digital.items():
            self.di[ch] = b

    def write_analog(self, values: Mapping[int, float]) -> None:
        super().write_analog(values)
        with self._lock:
            self._update()

    def write_pwm(self, values: Mapping[int, float]) -> None:
        super().write_pwm(values)
        with self._lock:
            self._update()

    def write_digital(self, values: Mapping[int, bool]) -> None:
        super().write_digital(values)
        with self._lock:
            self._update()

    # -- plant side -----------------------------------------------------------

    def motor_currents(self) -> list[float]:
        """Actual current [A] per joint (0 where no amplifier)."""
        with self._lock:
            out = [0.0] * 5
            for j, amp in self.amplifiers.items():
                out[j] = amp.current
            return out

    def inject_fault(self, joint: int, fault: AmplifierFault) -> None:
        """Make the amplifier of ``joint`` fault (it drops ready and current)."""
        with self._lock:
            self.amplifiers[joint].inject_fault(fault)
            self._update()

    def clear_fault(self, joint: int) -> None:
        """Remove the fault cause of ``joint``'s amplifier (clears on the next enable-low)."""
        with self._lock:
            self.amplifiers[joint].clear_fault()
            self._update()

    def set_switch(self, joint: int, closed: bool) -> None:
        """Plant side: the homing switch of ``joint`` is closed / open."""
        ch = self.channels.limit_switch[joint]
        if ch != NONE:
            self.set_inputs(digital={ch: closed if self.switch_active_high else not closed})

    def set_potentiometer(self, joint: int, volts: float) -> None:
        """Plant side: the potentiometer voltage [V] of ``joint``."""
        ch = self.channels.potentiometer[joint]
        if ch != NONE:
            self.set_inputs(analog={ch: volts})


# ------------------------------------------------------------------ Modbus server


class ModbusIONode:
    """Serve an :class:`EmulatedIOModule` with pymodbus on ``host:port``.

    Holding registers carry the analog and PWM outputs, coils the digital
    outputs, discrete inputs the digital inputs, input registers the analog
    inputs, at the addresses of ``layout``.  ``start()`` returns the bound
    port (``port=0`` picks a free one).  Use as a context manager."""

    def __init__(self, module: EmulatedIOModule, layout: ModbusLayout | None = None, *, host: str = "127.0.0.1",
                 port: int = 0, framer: str = "socket", serial_port: str | None = None, baudrate: int = 115200) -> None:
        self.module = module
        self.serial_port = serial_port  #: serve Modbus RTU on this serial device instead of TCP
        self.baudrate = baudrate
        self.layout = layout if layout is not None else ModbusLayout()
        self.host = host
        self.port = port
        self.framer = framer
        self.requests = 0
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._started = threading.Event()
        self._error: BaseException | None = None

    # -- the device model seen by pymodbus ----------------------------------

    def _device(self) -> Any:
        from pymodbus.simulator import DataType, SimData, SimDevice

        lay, m = self.layout, self.module

        def _bits(n: int) -> int:
            return max(16, (n + 15) // 16 * 16)

        n_hr = max(lay.analog_out_address + len(m.ao), lay.pwm_address + len(m.pwm))
        blocks = (
            [SimData(lay.digital_out_address, count=_bits(len(m.do)), values=False, datatype=DataType.BITS)],
            [SimData(lay.digital_in_address, count=_bits(len(m.di)), values=False, datatype=DataType.BITS)],
            [SimData(0, count=n_hr, values=0, datatype=DataType.REGISTERS)],
            [SimData(lay.analog_in_address, count=len(m.ai), values=0, datatype=DataType.REGISTERS)],
        )
        return SimDevice(id=0, simdata=blocks, action=self._action)

    async def _action(self, fc: int, start: int, address: int, count: int, registers: list[int],
                      values: list[Any] | None) -> None:
        from pymodbus.simulator.simutils import SimUtils

        self.requests += 1
        lay, m = self.layout, self.module
        if fc in (5, 15) and values is not None:
            first = address - lay.digital_out_address
            m.write_digital({first + i: bool(v) for i, v in enumerate(values) if 0 <= first + i < len(m.do)})
        elif fc in (6, 16) and values is not None:
            ao, pwm = {}, {}
            for i, reg in enumerate(values):
                a = address + i
                if 0 <= a - lay.analog_out_address < len(m.ao):
                    ao[a - lay.analog_out_address] = lay.register_to_volts(reg)
                elif 0 <= a - lay.pwm_address < len(m.pwm):
                    pwm[a - lay.pwm_address] = lay.register_to_duty(reg)
            if ao:
                m.write_analog(ao)
            if pwm:
                m.write_pwm(pwm)
        elif fc == 2:
            di = m.read_digital(range(len(m.di)))
            bits = [False] * (16 * len(registers))
            off = lay.digital_in_address - 16 * start
            for i, b in enumerate(di):
                if 0 <= off + i < len(bits):
                    bits[off + i] = b
            registers[:] = SimUtils.bitsToRegisters(bits)[: len(registers)]
        elif fc == 4:
            ai = m.read_analog(range(len(m.ai)))
            for i, v in enumerate(ai):
                k = lay.analog_in_address + i - start
                if 0 <= k < len(registers):
                    registers[k] = lay.volts_to_register(v)
        return None

    # -- lifecycle ---------------------------------------------------------------

    def start(self, timeout: float = 5.0) -> int:
        """Start serving in a background thread; returns the bound port."""
        if self._thread is not None:
            return self.port
        self._thread = threading.Thread(target=self._run, name="footpad-modbus-node", daemon=True)
        self._thread.start()
        if not self._started.wait(timeout):
            raise RuntimeError("emulated Modbus I/O node did not start in time")
        if self._error is not None:
            raise RuntimeError(f"emulated Modbus I/O node failed: {self._error}")
        return self.port

    def _run(self) -> None:
        from pymodbus import FramerType
        from pymodbus.server import ModbusSerialServer, ModbusTcpServer

        async def main() -> None:
            self._stop = asyncio.Event()
            server: Any
            if self.serial_port is not None:
                server = ModbusSerialServer(self._device(), framer=FramerType.RTU, port=self.serial_port,
                                            baudrate=self.baudrate)
                await server.serve_forever(background=True)
            else:
                server = ModbusTcpServer(self._device(), address=(self.host, self.port), framer=FramerType(self.framer))
                await server.serve_forever(background=True)
                sock = server.transport.sockets[0]
                self.port = sock.getsockname()[1]
            self._started.set()
            await self._stop.wait()
            await server.shutdown()

        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(main())
        except BaseException as exc:  # report start failures to start()
            self._error = exc
            self._started.set()
        finally:
            loop.close()

    def stop(self) -> None:
        """Stop the server and join its thread."""
        if self._thread is None:
            return
        if self._loop is not None and self._stop is not None and not self._loop.is_closed():
            try:
                self._loop.call_soon_threadsafe(self._stop.set)
            except RuntimeError:
                pass
        self._thread.join(timeout=5.0)
        self._thread = None

    def __enter__(self) -> "ModbusIONode":
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()


# ------------------------------------------------------------------ CANopen node


class CanopenIONode:
    """Serve an :class:`EmulatedIOModule` as a CiA 401 node on a python-can bus.

    SDO (expedited and segmented) through ``canopen.LocalNode`` with objects
    0x1000, 0x1017, 0x1800.., 0x6000, 0x6200, 0x6401, 0x6411; RPDOs applied
    only in OPERATIONAL; on each SYNC the TPDOs with transmission type 1..240
    are sent; heartbeat producer per 0x1017.  :meth:`stop_heartbeat`,
    :meth:`mute` and :meth:`send_raw` let tests break it."""

    def __init__(self, module: EmulatedIOModule, channel: str, layout: CanopenLayout | None = None, *,
                 interface: str = "virtual", heartbeat_ms: int = 0) -> None:
        self.module = module
        self.layout = layout if layout is not None else CanopenLayout()
        self.channel = channel
        self.interface = interface
        self.heartbeat_ms = heartbeat_ms
        self.network: Any = None
        self.node: Any = None
        self.muted = False
        self.syncs = 0
        self.dropped = 0  #: malformed RPDOs ignored
        self._tx_type = [1] * 4

    # -- object dictionary ----------------------------------------------------

    def _od(self) -> Any:
        from canopen import objectdictionary as od

        lay = self.layout
        d = od.ObjectDictionary()

        def var(name: str, index: int, sub: int, dtype: int, access: str, default: int | None = None) -> Any:
            v = od.ODVariable(name, index, sub)
            v.data_type = dtype
            v.access_type = access
            v.default = default
            return v

        functionality = 0x000F << 16  # digital in / out, analog in / out present
        d.add_object(var("Device type", OD_DEVICE_TYPE, 0, od.UNSIGNED32, "ro", functionality | PROFILE_GENERIC_IO))
        d.add_object(var("Producer heartbeat time", OD_HEARTBEAT_PRODUCER, 0, od.UNSIGNED16, "rw", self.heartbeat_ms))
        for k in range(4):
            rec = od.ODRecord(f"TPDO{k + 1} communication", OD_TPDO_COMM + k)
            rec.add_member(var("Highest sub-index", OD_TPDO_COMM + k, 0, od.UNSIGNED8, "ro", 2))
            rec.add_member(var("COB-ID", OD_TPDO_COMM + k, 1, od.UNSIGNED32, "rw", TPDO_COB[k] + lay.node_id))
            rec.add_member(var("Transmission type", OD_TPDO_COMM + k, 2, od.UNSIGNED8, "rw", 1))
            d.add_object(rec)
            # the predefined CiA 401 mapping (informative: PDOs are encoded directly)
            if k == 0:
                entries = [(OD_DIGITAL_IN << 16) | (s << 8) | 8 for s in range(1, (lay.n_digital_in + 7) // 8 + 1)]
            else:
                first = 4 * (k - 1)
                entries = [(OD_ANALOG_IN << 16) | ((first + s) << 8) | 16
                           for s in range(1, 5) if first + s <= lay.n_analog_in]
            mrec = od.ODRecord(f"TPDO{k + 1} mapping", 0x1A00 + k)
            mrec.add_member(var("Number of mapped objects", 0x1A00 + k, 0, od.UNSIGNED8, "rw", len(entries)))
            for s in range(1, 9):
                value = entries[s - 1] if s <= len(entries) else 0
                mrec.add_member(var(f"Mapped object {s}", 0x1A00 + k, s, od.UNSIGNED32, "rw", value))
            d.add_object(mrec)
        for index, name, n, dtype, access in (
            (OD_DIGITAL_IN, "Read input 8-bit", (lay.n_digital_in + 7) // 8, od.UNSIGNED8, "ro"),
            (OD_DIGITAL_OUT, "Write output 8-bit", (lay.n_digital_out + 7) // 8, od.UNSIGNED8, "rw"),
            (OD_ANALOG_IN, "Read analog input 16-bit", lay.n_analog_in, od.INTEGER16, "ro"),
            (OD_ANALOG_OUT, "Write analog output 16-bit", lay.n_analog_out, od.INTEGER16, "rw"),
        ):
            rec = od.ODRecord(name, index)
            rec.add_member(var("Number of entries", index, 0, od.UNSIGNED8, "ro", n))
            for s in range(1, n + 1):
                rec.add_member(var(f"{name} {s}", index, s, dtype, access, 0))
            d.add_object(rec)
        return d

    def _on_sdo_read(self, index: int, subindex: int, od: Any) -> int | None:
        lay, m = self.layout, self.module
        if subindex == 0:
            return None
        if index == OD_DIGITAL_IN:
            levels = m.read_digital(range(lay.n_digital_in))
            return encode_digital(levels)[subindex - 1]
        if index == OD_DIGITAL_OUT:
            return encode_digital(m.do[: lay.n_digital_out])[subindex - 1]
        if index == OD_ANALOG_IN:
            return lay.volts_to_count(m.read_analog([subindex - 1])[0])
        if index == OD_ANALOG_OUT:
            return lay.volts_to_count(m.ao[subindex - 1])
        return None

    def _on_sdo_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        lay, m = self.layout, self.module
        if index == OD_DIGITAL_OUT and subindex >= 1:
            byte = data[0]
            first = 8 * (subindex - 1)
            m.write_digital({first + i: bool(byte >> i & 1) for i in range(8) if first + i < lay.n_digital_out})
        elif index == OD_ANALOG_OUT and subindex >= 1:
            (count,) = struct.unpack("<h", bytes(data))
            m.write_analog({subindex - 1: lay.count_to_volts(count)})
        elif OD_TPDO_COMM <= index < OD_TPDO_COMM + 4 and subindex == 2:
            self._tx_type[index - OD_TPDO_COMM] = data[0]

    # -- PDO / SYNC --------------------------------------------------------------

    @property
    def operational(self) -> bool:
        """True in NMT OPERATIONAL (PDOs are served)."""
        return self.node is not None and self.node.nmt.state == "OPERATIONAL"

    def _on_rpdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        lay, m = self.layout, self.module
        if self.muted or not self.operational:
            return
        try:
            if can_id == RPDO_COB[0] + lay.node_id:
                levels = decode_digital(bytes(data), lay.n_digital_out)
                m.write_digital(dict(enumerate(levels)))
            else:
                k = [RPDO_COB[1 + i] + lay.node_id for i in range(3)].index(can_id)
                first, n = lay.analog_pdos(lay.n_analog_out)[k]
                counts = decode_analog(bytes(data), n)
                m.write_analog({first + i: lay.count_to_volts(c) for i, c in enumerate(counts)})
        except (ProtocolError, ValueError, IndexError):
            self.dropped += 1

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if self.muted or not self.operational:
            return
        self.syncs += 1
        self.send_inputs()

    def send_inputs(self) -> None:
        """Transmit the input TPDOs (what a SYNC triggers)."""
        lay, m = self.layout, self.module
        if lay.n_digital_in and 1 <= self._tx_type[0] <= 240:
            self.network.send_message(TPDO_COB[0] + lay.node_id, encode_digital(m.read_digital(range(lay.n_digital_in))))
        volts = m.read_analog(range(lay.n_analog_in))
        for k, (first, n) in enumerate(lay.analog_pdos(lay.n_analog_in)):
            if 1 <= self._tx_type[1 + k] <= 240:
                counts = [lay.volts_to_count(v) for v in volts[first:first + n]]
                self.network.send_message(TPDO_COB[1 + k] + lay.node_id, encode_analog(counts))

    def send_raw(self, can_id: int, data: bytes) -> None:
        """Put any frame on the bus (for malformed-frame tests)."""
        self.network.send_message(can_id, bytes(data))

    # -- lifecycle ---------------------------------------------------------------

    def start(self) -> "CanopenIONode":
        """Connect to the bus, boot (boot-up message) and enter PRE-OPERATIONAL."""
        import canopen

        self.network = canopen.Network()
        self.network.NOTIFIER_CYCLE = 0.05  # quick disconnect
        self.network.connect(interface=self.interface, channel=self.channel)
        self.node = canopen.LocalNode(self.layout.node_id, self._od())
        self.node.add_read_callback(self._on_sdo_read)
        self.node.add_write_callback(self._on_sdo_write)
        self.network.add_node(self.node)
        lay = self.layout
        for k in range(4):
            self.network.subscribe(RPDO_COB[k] + lay.node_id, self._on_rpdo)
        self.network.subscribe(SYNC_COB, self._on_sync)
        self.node.nmt.send_command(0x81)  # reset: boot-up message
        self.node.nmt.send_command(0x80)  # -> PRE-OPERATIONAL, heartbeat per 0x1017
        return self

    def stop_heartbeat(self) -> None:
        """Stop producing heartbeats (the node 'disappears' for a monitor)."""
        if self.node is not None:
            self.node.nmt.stop_heartbeat()

    def mute(self, muted: bool = True) -> None:
        """Stop answering PDOs / SYNC (SDO still served) and stop the heartbeat."""
        self.muted = muted
        if muted:
            self.stop_heartbeat()

    def stop(self) -> None:
        """Stop the heartbeat and leave the bus (idempotent)."""
        if self.network is not None:
            try:
                self.stop_heartbeat()
                self.network.disconnect()
            finally:
                self.network = None

    def __enter__(self) -> "CanopenIONode":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()


def default_amplifiers(channels: ChannelMap, base: EsconChannelConfig | None = None) -> dict[int, EsconChannelConfig]:
    """ESCON configs wired per ``channels`` (copies of ``base`` with the
    channel numbers filled in), for every joint with a set-value channel."""
    import dataclasses

    out = {}
    for j in channels.amplifier_joints():
        kw = dict(set_value_channel=channels.set_value[j], enable_channel=channels.enable[j],
                  ready_channel=channels.ready[j], monitor_channel=channels.monitor[j])
        out[j] = dataclasses.replace(base, **kw) if base is not None else EsconChannelConfig(**kw)
    return out


__all__ = ["AmplifierModel", "EmulatedIOModule", "ModbusIONode", "CanopenIONode", "default_amplifiers"]
