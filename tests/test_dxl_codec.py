"""Protocol 2.0 framing against the e-Manual's example packets (ROBOTIS e-Manual, Protocol 2.0), and properties."""

import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from goniorig.drivers.dxl_codec import crc16, has_unstuffed_header, packet, status, stuff, take_packet, unstuff

# Communication from the manual (e-Manual Protocol 2.0 examples).
PING_1 = "FF FF FD 00 01 03 00 01 19 4E"
PING_1_REPLY_XM430_W210 = "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"
READ_POS_1 = "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"
READ_POS_1_REPLY_166 = "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0"
WRITE_GOAL_512 = "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"
WRITE_REPLY = "FF FF FD 00 01 04 00 55 00 A1 0C"


def b(hexstr: str) -> bytes:
    return bytes.fromhex(hexstr)


def test_crc_check_value():
    assert crc16(b"123456789") == 0xFEE8  # CRC-16/UMTS
    assert crc16(b("FFFFFD0001030001")) == 0x4E19


@pytest.mark.parametrize(
    ("built", "manual"),
    [
        (packet(1, 0x01), PING_1),
        (status(1, 0, struct.pack("<HB", 1030, 38)), PING_1_REPLY_XM430_W210),
        (packet(1, 0x02, struct.pack("<HH", 132, 4)), READ_POS_1),
        (status(1, 0, struct.pack("<i", 166)), READ_POS_1_REPLY_166),
        (packet(1, 0x03, struct.pack("<Hi", 116, 512)), WRITE_GOAL_512),
        (status(1, 0), WRITE_REPLY),
    ],
)
def test_manual_examples(built, manual):
    assert built == b(manual)


@pytest.mark.parametrize("manual", [PING_1, READ_POS_1, WRITE_GOAL_512, WRITE_REPLY, READ_POS_1_REPLY_166])
def test_parse_manual_examples(manual):
    buf = bytearray(b"\x00\x13" + b(manual))  # leading noise is dropped
    pkt = take_packet(buf)
    assert pkt is not None and pkt.crc_ok and pkt.stuffing_ok and pkt.dxl_id == 1
    assert not buf


def test_stuffing_example():
    # Goal Position −131073 = FF FF FD FF: the transmitter must insert FD after FF FF FD
    pkt = packet(1, 0x03, struct.pack("<Hi", 116, -131073))
    assert b"\xff\xff\xfd\xfd\xff" in pkt
    assert pkt[5] == 10  # Length counts the inserted byte
    parsed = take_packet(bytearray(pkt))
    assert parsed.crc_ok and parsed.params == struct.pack("<Hi", 116, -131073)


def test_damaged_crc_is_flagged():
    raw = bytearray(b(READ_POS_1))
    raw[-1] ^= 1
    assert not take_packet(raw).crc_ok


@given(st.binary(max_size=40))
def test_unstuff_inverts_stuff(data):
    assert unstuff(stuff(data)) == data
    assert not has_unstuffed_header(stuff(data))


@given(st.integers(0, 252), st.integers(0, 255), st.lists(st.sampled_from([0x00, 0x01, 0xFD, 0xFF]), max_size=24))
def test_packet_round_trip(dxl_id, inst, params):
    params = bytes(params)
    buf = bytearray(packet(dxl_id, inst, params))
    parsed = take_packet(buf)
    assert (parsed.dxl_id, parsed.inst, parsed.params, parsed.crc_ok) == (dxl_id, inst, params, True)


@given(st.binary(max_size=64))
def test_parser_never_raises_on_garbage(data):
    buf = bytearray(data)
    while take_packet(buf) is not None:
        pass
