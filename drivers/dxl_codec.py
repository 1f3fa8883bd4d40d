"""Dynamixel Protocol 2.0 framing: CRC-16, byte stuffing, packet build and parse (ROBOTIS e-Manual, Protocol 2.0).

Used by the servo emulator and by the byte-exact transcript tests. The driver itself frames its
packets with the official SDK (with our stuffing fix); the transcript tests check both against the
e-Manual's example packets, so a framing bug shared by driver and emulator cannot hide.
"""

from __future__ import annotations

import struct

HEADER = b"\xff\xff\xfd\x00"
STATUS = 0x55
BROADCAST_ID = 0xFE


def _crc_table() -> list[int]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        table.append(crc)
    return table


_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/UMTS: polynomial 0x8005, init 0, no reflection, no final XOR (check("123456789") = 0xFEE8)."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD in INST..PARAMS (the transmit rule)."""
    if b"\xff\xff\xfd" not in body:  # nothing to stuff (nearly every packet)
        return bytes(body)
    out = bytearray()
    for b in body:
        out.append(b)
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the 0xFD inserted after each FF FF FD (the receive rule), scanning the original bytes."""
    if b"\xff\xff\xfd" not in body:  # nothing stuffed (nearly every packet)
        return bytes(body)
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd" and i + 1 < len(body) and body[i + 1] == 0xFD:
            i += 1  # skip the stuffed FD
        i += 1
    return bytes(out)


def has_unstuffed_header(body: bytes) -> bool:
    """True if INST..PARAMS contain FF FF FD not followed by the stuffing FD (a transmitter that did not stuff)."""
    for i in range(len(body) - 2):
        if body[i : i + 3] == b"\xff\xff\xfd" and (i + 3 >= len(body) or body[i + 3] != 0xFD):
            return True
    return False


def packet(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    """An instruction packet: header, ID, length, stuffed INST+PARAMS, CRC (little-endian)."""
    body = stuff(bytes([inst]) + params)
    pkt = HEADER + bytes([dxl_id]) + struct.pack("<H", len(body) + 2) + body
    return pkt + struct.pack("<H", crc16(pkt))


def status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A status packet (INST 0x55, then the error byte)."""
    return packet(dxl_id, STATUS, bytes([error]) + params)


class Parsed:
    """One received packet: id, instruction, unstuffed params, and whether its CRC was good."""

    __slots__ = ("dxl_id", "inst", "params", "crc_ok", "raw", "stuffing_ok")

    def __init__(self, dxl_id, inst, params, crc_ok, raw, stuffing_ok):
        self.dxl_id, self.inst, self.params, self.crc_ok, self.raw, self.stuffing_ok = (
            dxl_id,
            inst,
            params,
            crc_ok,
            raw,
            stuffing_ok,
        )


def take_packet(buf: bytearray) -> Parsed | None:
    """Remove and return the first complete packet in ``buf`` (bytes before a header are dropped).

    Parses by the Length field; returns None if no complete packet is there yet.
    """
    while True:
        i = buf.find(HEADER)
        if i < 0:
            # keep a possible partial header at the end
            keep = max(0, len(buf) - 3)
            del buf[:keep]
            return None
        if i:
            del buf[:i]
        if len(buf) < 7:
            return None
        length = buf[5] | buf[6] << 8
        if length < 3 or length > 1024:
            del buf[:1]  # not a real header: resynchronise after it
            continue
        if len(buf) < 7 + length:
            return None
        raw = bytes(buf[: 7 + length])
        del buf[: 7 + length]
        crc_ok = crc16(raw[:-2]) == (raw[-2] | raw[-1] << 8)
        stuffed = raw[7:-2]
        body = unstuff(stuffed)
        return Parsed(raw[4], body[0], body[1:], crc_ok, raw, not has_unstuffed_header(stuffed))
