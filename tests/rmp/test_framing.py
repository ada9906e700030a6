"""USB framing: worked checksums, both directions, resynchronisation after garbage."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from app.robot.rmp import codec
from app.robot.rmp.codec import CanFrame, UsbDecoder


def test_worked_checksum_of_a_100_count_motion_command_is_0x3f() -> None:
    msg = codec.encode_usb_to_rmp(codec.encode_motion(100, 0))
    assert msg.hex(" ").upper() == "F0 55 00 00 00 00 04 13 00 00 64 00 00 00 00 00 00 3F"
    assert codec.checksum(bytes.fromhex("F05500000000041300006400000000000000")) == 0x3F


def test_worked_checksum_of_shutdown_is_0xa4() -> None:
    msg = codec.encode_usb_to_rmp(codec.shutdown())
    assert msg[6:8] == b"\x04\x12"
    assert msg[17] == 0xA4


def test_rmp_to_host_header_carries_the_left_aligned_id() -> None:
    f = CanFrame(0x0404, bytes.fromhex("49C20000099D0001"))
    msg = codec.encode_usb_from_rmp(f)
    assert len(msg) == 18 and msg[2] == 0xAA
    assert ((msg[4] << 3) | (msg[5] >> 5)) == 0x0404
    assert UsbDecoder("from_rmp").feed(msg) == [f]


def test_host_to_rmp_messages_decode_on_the_rmp_side() -> None:
    f = codec.encode_motion(-300, 77)
    assert UsbDecoder("to_rmp").feed(codec.encode_usb_to_rmp(f)) == [f]


def test_frames_split_across_reads_are_reassembled() -> None:
    frames = [CanFrame(0x0400 + i, bytes([i] * 8)) for i in range(8)]
    stream = b"".join(codec.encode_usb_from_rmp(f) for f in frames)
    dec = UsbDecoder()
    got: list[CanFrame] = []
    for i in range(0, len(stream), 7):
        got += dec.feed(stream[i : i + 7])
    assert got == frames
    assert dec.stats.frames == 8 and dec.stats.bad_frames == 0 and dec.pending == 0


def test_decoder_resyncs_after_garbage_including_false_start_bytes() -> None:
    good = [CanFrame(0x0401, bytes(8)), CanFrame(0x0402, bytes(range(8)))]
    garbage = bytes([0x13, 0xF0, 0x00, 0xF0, 0x55, 0x01, 0x02, 0xF0])
    stream = (
        garbage
        + codec.encode_usb_from_rmp(good[0])
        + b"\x00\xff"
        + (codec.encode_usb_from_rmp(good[1]))
    )
    dec = UsbDecoder()
    assert dec.feed(stream) == good
    assert dec.stats.skipped_bytes > 0
    assert dec.pending == 0


def test_bad_checksum_is_counted_and_the_next_frame_still_decodes() -> None:
    a = bytearray(codec.encode_usb_from_rmp(CanFrame(0x0403, bytes(8))))
    a[12] ^= 0x40  # corrupt one data byte
    b = CanFrame(0x0404, bytes.fromhex("FC19FFFFFFACFFFF"))
    dec = UsbDecoder()
    assert dec.feed(bytes(a) + codec.encode_usb_from_rmp(b)) == [b]
    assert dec.stats.bad_frames == 1
    assert dec.stats.frames == 1


def test_channel_b_frames_are_dropped_and_counted() -> None:
    f = CanFrame(0x0406, bytes(8))
    dec = UsbDecoder()
    assert dec.feed(codec.encode_usb_from_rmp(f, channel=codec.CHANNEL_B)) == []
    assert dec.stats.channel_b == 1 and dec.stats.bad_frames == 0


def test_unknown_channel_byte_is_a_bad_frame() -> None:
    msg = bytearray(codec.encode_usb_from_rmp(CanFrame(0x0406, bytes(8))))
    msg[2] = 0x11
    msg[17] = codec.checksum(bytes(msg))
    dec = UsbDecoder()
    assert dec.feed(bytes(msg)) == []
    assert dec.stats.bad_frames == 1


def test_partial_frame_waits_for_the_rest() -> None:
    msg = codec.encode_usb_from_rmp(CanFrame(0x0405, bytes(8)))
    dec = UsbDecoder()
    assert dec.feed(msg[:10]) == []
    assert dec.pending == 10
    assert dec.feed(msg[10:]) == [CanFrame(0x0405, bytes(8))]


@settings(max_examples=100, deadline=None, derandomize=True)
@given(
    ids=st.lists(
        st.sampled_from([0x0400 + i for i in range(8)] + [0x0680]), min_size=1, max_size=12
    ),
    payload=st.binary(min_size=8, max_size=8),
    garbage=st.lists(
        st.binary(max_size=30).map(lambda b: b.replace(b"\xf0", b"\x0f")), max_size=12
    ),
    chunk=st.integers(min_value=1, max_value=40),
)
def test_every_frame_survives_garbage_between_frames_and_any_chunking(
    ids: list[int], payload: bytes, garbage: list[bytes], chunk: int
) -> None:
    frames = [CanFrame(i, payload) for i in ids]
    parts = []
    for k, f in enumerate(frames):
        parts.append(garbage[k] if k < len(garbage) else b"")
        parts.append(codec.encode_usb_from_rmp(f))
    stream = b"".join(parts)
    dec = UsbDecoder()
    got: list[CanFrame] = []
    for i in range(0, len(stream), chunk):
        got += dec.feed(stream[i : i + chunk])
    assert got == frames
    assert dec.stats.skipped_bytes == sum(len(g) for g in garbage[: len(frames)])
