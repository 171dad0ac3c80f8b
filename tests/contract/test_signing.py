"""MAVLink 2 signing on the fast path (auvlink.wire) against pymavlink's own signing, and the key
files (auvlink.signing): docs/hil.md "Signing"."""

from __future__ import annotations

import hashlib
import os
import stat

import pytest

from auvlink import signing, wire
from auvlink.signing import SigningKeyError

KEY = signing.key_from_passphrase("correct horse battery staple")
T0 = signing.signing_timestamp(1.8e9)


def keyed(sysid: int, compid: int, key: bytes = KEY, timestamp: int = T0, link_id: int = 0):
    mav = wire.make_mav(sysid, compid)
    signing.enable(mav, key, timestamp=timestamp, link_id=link_id)
    return mav


def reply(mav, t_us: int = 100_000) -> bytes:
    return (wire.HEARTBEAT.pack(mav, type=12, autopilot=0, base_mode=129, custom_mode=3, system_status=4)
            + wire.HIL_ACTUATOR_CONTROLS.pack(mav, time_usec=t_us, controls=[0.25] * 16, mode=129, flags=1))


def sample(message: wire.Message) -> dict:
    return wire._sample(message, zero=False)


@pytest.mark.parametrize("message", wire.MESSAGES, ids=lambda m: m.name)
def test_signed_frames_are_pymavlinks_bytes_and_advance_the_timestamp_alike(message):
    ours, theirs = keyed(7, 42, link_id=5), keyed(7, 42, link_id=5)
    for _ in range(3):
        assert message.pack(ours, **sample(message)) == message.pymavlink_pack(theirs, sample(message))
    assert ours.signing.timestamp == theirs.signing.timestamp == T0 + 3


def test_a_signed_frame_has_the_flag_and_the_13_byte_signature_block():
    mav = keyed(1, 1, link_id=9)
    frame = wire.HEARTBEAT.pack(mav, type=12, autopilot=0, base_mode=0, custom_mode=0, system_status=4)
    assert frame[2] == wire.IFLAG_SIGNED
    assert frame[-13] == 9 and int.from_bytes(frame[-12:-6], "little") == T0
    assert frame[-6:] == hashlib.sha256(KEY + frame[:-6]).digest()[:6]


def test_pymavlink_accepts_the_fast_paths_signed_frames_and_the_fast_path_pymavlinks():
    checker = keyed(1, 51)
    got = checker.parse_buffer(reply(keyed(1, 1)))
    assert [m.get_type() for m in got] == ["HEARTBEAT", "HIL_ACTUATOR_CONTROLS"]
    assert checker.signing.goodsig_count == 2
    sender = keyed(1, 1)
    theirs = b"".join(m.pack(sender) for m in (
        wire.HEARTBEAT.pymavlink_class(12, 0, 129, 3, 4, 3),
        wire.HIL_ACTUATOR_CONTROLS.pymavlink_class(100_000, [0.25] * 16, 129, 1)))
    frames = wire.parse_frames(theirs, wire.REPLY_KINDS, keyed(1, 51).signing)
    assert frames is not None and [f.name for f in frames] == ["HEARTBEAT", "HIL_ACTUATOR_CONTROLS"]


def test_unsigned_wrong_key_and_replayed_datagrams_are_refused_and_leave_the_stream_usable():
    receiver = keyed(1, 51)
    sender = keyed(1, 1)
    good = reply(sender)
    for hostile in (reply(wire.make_mav(1, 1)),                                        # unsigned
                    reply(keyed(1, 1, key=signing.key_from_passphrase("guess"))),      # wrong key
                    reply(keyed(1, 1, key=signing.key_from_passphrase("guess"), timestamp=2**48 - 10))):
        frames, reason = wire.parse(hostile, wire.REPLY_KINDS, receiver)
        assert frames == [] and reason.startswith(wire.BAD_SIGNATURE)
    assert receiver.signing.stream_timestamps == {}          # a forged far-future timestamp recorded nothing
    frames, reason = wire.parse(good, wire.REPLY_KINDS, receiver)
    assert len(frames) == 2 and reason == ""
    frames, reason = wire.parse(good, wire.REPLY_KINDS, receiver)                       # the same bytes again
    assert frames == [] and reason.startswith(wire.BAD_SIGNATURE)
    again = wire.resign(good, sender.signing)                                            # sent again, re-signed
    assert again != good and len(again) == len(good)
    assert [f.name for f in wire.parse(again, wire.REPLY_KINDS, receiver)[0]] == ["HEARTBEAT", "HIL_ACTUATOR_CONTROLS"]
    assert [m.get_type() for m in keyed(1, 51).parse_buffer(wire.resign(good, sender.signing))] == [
        "HEARTBEAT", "HIL_ACTUATOR_CONTROLS"]


def test_a_new_stream_more_than_a_minute_behind_is_refused_as_pymavlink_does():
    stale = reply(keyed(1, 1, timestamp=T0 - 6000 * 1000 - 10))
    assert wire.parse(stale, wire.REPLY_KINDS, keyed(1, 51))[0] == []
    assert [m.get_type() for m in keyed(1, 51).parse_buffer(stale)] == ["BAD_DATA", "BAD_DATA"]


def test_an_unkeyed_end_takes_signed_frames_through_pymavlink():
    frames, reason = wire.parse(reply(keyed(1, 1)), wire.REPLY_KINDS, wire.make_mav(1, 51))
    assert [f.name for f in frames] == ["HEARTBEAT", "HIL_ACTUATOR_CONTROLS"] and reason == ""


def test_passphrases_hash_as_mavproxy_does():
    # MAVProxy goes in beside the test extra (README "Install", .ci/run): without it, nothing to compare
    SigningModule = pytest.importorskip("MAVProxy.modules.mavproxy_signing").SigningModule

    assert SigningModule.passphrase_to_key(None, "abc") == signing.key_from_passphrase("abc")  # type: ignore[arg-type]
    assert len(signing.key_from_passphrase(signing.new_passphrase())) == 32


def test_key_files_are_created_private_and_refused_when_others_can_read_them(tmp_path):
    path = tmp_path / "hil.key"
    passphrase = signing.write_new_key_file(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert signing.read_key_file(path) == signing.key_from_passphrase(passphrase)
    with pytest.raises(SigningKeyError, match="cannot create"):
        signing.write_new_key_file(path)                       # never overwritten
    os.chmod(path, 0o644)
    with pytest.raises(SigningKeyError, match=r"accessible to other users \(mode 644; chmod 600"):
        signing.read_key_file(path)
    empty = tmp_path / "empty.key"
    empty.write_text("\n")
    os.chmod(empty, 0o600)
    with pytest.raises(SigningKeyError, match="empty signing key"):
        signing.read_key_file(empty)
    with pytest.raises(SigningKeyError, match="cannot read"):
        signing.read_key_file(tmp_path / "missing.key")


def test_the_hil_key_comes_from_the_file_else_the_environment_else_none(tmp_path):
    path = tmp_path / "k"
    passphrase = signing.write_new_key_file(path)
    env = {signing.HIL_KEY_ENV: "from the environment"}
    assert signing.hil_key(path, env) == signing.key_from_passphrase(passphrase)
    assert signing.hil_key(None, env) == signing.key_from_passphrase("from the environment")
    assert signing.hil_key(None, {}) is None


def test_an_idle_heartbeat_is_signed_no_earlier_than_the_wall_time_given():
    """An autopilot that has waited minutes for its simulator: its heartbeat's timestamp is caught
    up to the wall time, so the simulator (whose own timestamp is its start) takes the stream."""
    from autopilot.app import Vehicle

    vehicle = Vehicle()
    vehicle.sign_hil(KEY, timestamp=T0)
    late = T0 + 10 * 6000 * 1000                               # ten minutes later
    frame = vehicle.idle_heartbeat(late)
    assert int.from_bytes(frame[-12:-6], "little") == late
    simulator = keyed(1, 51, timestamp=late + 1000)
    assert [f.name for f in wire.parse(frame, wire.REPLY_KINDS, simulator)[0]] == ["HEARTBEAT"]
    stale = Vehicle()
    stale.sign_hil(KEY, timestamp=T0)
    assert wire.parse(stale.idle_heartbeat(), wire.REPLY_KINDS, keyed(1, 51, timestamp=late))[0] == []
