"""Byte-pair replay (after pymeasure's ``expected_protocol``): a driver against an injected transport
that expects exact request bytes and answers with exact reply bytes, from the reference frames of
Konica Minolta's specification and public implementations, with no pty and no emulator."""

from decimal import Decimal

import pytest

from goniorig.drivers.base import ManualClock, ProtocolError
from goniorig.drivers.cl200a import CL200A, CL200AConfig
from goniorig.drivers.t10a import T10A, T10AConfig
from goniorig.drivers.t10a_codec import encode_value, frame, long_frame


class Replay:
    """A serial-like transport: each write must be the next expected request; its reply is queued."""

    def __init__(self, pairs):
        self.pairs = list(pairs)
        self.pending = bytearray()
        self.closed = False

    def write(self, data: bytes) -> int:
        assert self.pairs, f"unexpected request {data!r}"
        want, reply = self.pairs.pop(0)
        assert data == want, f"sent {data!r}, expected {want!r}"
        self.pending += reply or b""
        return len(data)

    def read(self, n: int = 1) -> bytes:
        out, self.pending[:] = bytes(self.pending[:n]), self.pending[n:]
        return out

    @property
    def in_waiting(self) -> int:
        return len(self.pending)

    def reset_input_buffer(self) -> None:
        pass  # a reply is queued only once its request is written

    def close(self) -> None:
        self.closed = True


PC_MODE = (b"\x0200541   \x0313\r\n", b"\x020054    \x0302\r\n")  # illumeasure's reply
READ_AUTO = b"\x0200100200\x0300\r\n"  # command 10: run, CCF off, auto range (KMSE A58U-CS.01.02E p. 26)


def conditions(rng: str = "3", value: str = "+99994"):
    """The first command 10 (auto range): its reply, of the previous conditions, is discarded
    (KMSE A58U-CS.01.02E p. 7); here it carries a value that must never be returned."""
    return (READ_AUTO, long_frame(0, "10", f"0 {rng}0", value + " " * 12))


def test_t10a_reads_the_reference_reply():
    t = Replay([PC_MODE, conditions(), (READ_AUTO, b"\x0200100 30+12344            \x030A\r\n")])
    clock = ManualClock()
    with T10A(T10AConfig("replay", timeout_s=0.05), clock=clock, transport=t) as m:
        assert clock.now() >= 0.5 + 3.0  # 500 ms after command 54, 3 s after the conditions (p. 7)
        r = m.read()
    assert r.ok and r.value == float(Decimal(1234)) and r.range == "3" and r.flags == ()
    assert t.closed and not t.pairs


def spec_reply(status: str, value: str) -> bytes:
    return long_frame(0, "10", status, value + " " * 12)


@pytest.mark.parametrize(
    ("status", "field", "value", "flags"),
    [
        ("0730", "+12344", 1234.0, ()),  # error digit '7': normal operation (p. 27)
        ("0 32", "+12344", 1234.0, ()),  # battery '2': normal (p. 27)
        ("0 33", "+12344", 1234.0, ("low_battery",)),  # battery '3': low (p. 27)
        ("0 31", "+12344", 1234.0, ("low_battery",)),  # battery '1': low (p. 27)
        ("0 30", "+ 1234", 123.0, ()),  # the specification's field for 123 lx (p. 22)
        ("0 30", "=00000", 0.0, ()),  # sign '=': a zero reading (pp. 21–22)
        ("0730", "=00000", 0.0, ()),
    ],
)
def test_t10a_status_and_value_fields_of_the_specification(status, field, value, flags):
    t = Replay([PC_MODE, conditions(), (READ_AUTO, spec_reply(status, field))])
    with T10A(T10AConfig("replay", timeout_s=0.05), clock=ManualClock(), transport=t) as m:
        r = m.read()
    assert r.ok and r.value == value and r.flags == flags and not t.pairs


def test_t10a_discards_a_reading_whose_range_changed():
    """p. 27: a reading in another range than the previous one's is discarded and asked again."""
    t = Replay(
        [
            PC_MODE,
            conditions("1", "+29991"),
            (READ_AUTO, spec_reply("0 30", "+00302")),  # range 1 -> 3: discarded
            (READ_AUTO, spec_reply("0 30", "+14754")),
        ]
    )
    clock = ManualClock()
    with T10A(T10AConfig("replay", timeout_s=0.05), clock=clock, transport=t) as m:
        t0 = clock.now()
        r = m.read()
    assert r.ok and r.value == 1475.0 and r.range == "3" and clock.now() - t0 >= 0.5 and not t.pairs


def test_t10a_window_reader_gets_the_discarded_reading_flagged_until_the_meter_measures_anew():
    """read_window (a scan placing replies in the meter's windows) never reads a later window in
    place of one whose range changed: it returns it flagged; the same reply asked again within a
    measuring period is the same measurement, still flagged; a period on, the new one is taken."""
    changed = spec_reply("0 30", "+00304")  # 30 lx in range 3
    t = Replay([PC_MODE, conditions("1", "+29991"), (READ_AUTO, changed), (READ_AUTO, changed), (READ_AUTO, changed)])
    clock = ManualClock()
    with T10A(T10AConfig("replay", timeout_s=0.05), clock=clock, transport=t) as m:
        first, again = m.read_window(), m.read_window()
        clock.advance(0.5)
        later = m.read_window()
    assert first.flags == again.flags == ("range_changed",) and not first.ok and not again.ok
    assert later.ok and later.value == 30.0 and later.range == "3" and not t.pairs


def test_t10a_unknown_error_digit_is_a_protocol_error():
    t = Replay([PC_MODE, conditions(), (READ_AUTO, spec_reply("0430", "+12344"))] * 1)
    with T10A(T10AConfig("replay", timeout_s=0.05), clock=ManualClock(), transport=t) as m:
        with pytest.raises(ProtocolError, match="unknown error digit '4'"):
            m.read()


def test_t10a_over_range_and_low_battery_from_the_reference_reply():
    reply = b"\x0200100531+56781            \x0313\r\n"  # error '5', battery '1' (KMSE A58U-CS.01.02E p. 27)
    t = Replay([PC_MODE, conditions("3"), (READ_AUTO, reply)])
    with T10A(T10AConfig("replay", timeout_s=0.05), clock=ManualClock(), transport=t) as m:
        r = m.read()
    assert not r.ok and set(r.flags) == {"over_range", "low_battery"} and r.value != r.value


def test_t10a_refused_pc_mode_is_an_error():
    t = Replay([(PC_MODE[0], b"\x0200541   \x0313\r\n")])  # a status that is not blank
    with pytest.raises(ProtocolError, match="refused PC connection mode"):
        T10A(T10AConfig("replay", timeout_s=0.05), clock=ManualClock(), transport=t).open()
    assert t.closed


def test_cl200a_sequence_and_values_by_replay():
    def reply(cmd, *values):
        return long_frame(0, cmd, "1 10", "".join(encode_value(v) for v in values))

    t = Replay(
        [
            PC_MODE,
            (b"\x0299551  0\x0302\r\n", None),  # hold: no reply
            (frame(0, "40", "10  "), frame(0, "40", "1  0")),
            (frame(99, "40", "21  "), None),  # take a measurement: no reply
            (frame(0, "02", "1200"), reply("02", 523.4, 0.3455, 0.3559)),
            (frame(0, "03", "1200"), reply("03", 523.4, 0.2100, 0.4868)),
            (frame(0, "08", "1200"), reply("08", 523.4, 5002.0, 0.0021)),
        ]
    )
    with CL200A(CL200AConfig("replay", timeout_s=0.05), clock=ManualClock(), transport=t) as m:
        r = m.read()
    assert r.ok and r.value == pytest.approx(523.4) and r.range == "1"
    assert r.extra == pytest.approx(
        {"x": 0.3455, "y": 0.3559, "u_prime": 0.21, "v_prime": 0.4868, "cct_k": 5002.0, "duv": 0.0021}
    )
    assert not t.pairs
