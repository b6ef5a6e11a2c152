import io
import pickle
import zipfile

import numpy as np
import pytest

from escli import checkpoint
from escli.errors import CheckpointError
from escli.es import ESState


def state(it=3):
    s = ESState.initial(np.arange(10, dtype=np.float32), 4)
    return ESState(s.theta_d, s.opt, s.obstat, it, 57)


def test_round_trip_is_exact(tmp_path):
    store = checkpoint.CheckpointStore(tmp_path, keep=2)
    path = store.save(state(), {"timesteps": 5}, "name = 'x'\n")
    ck = checkpoint.load(path)
    assert np.array_equal(ck.state.theta_d, state().theta_d)
    assert ck.state.iteration == 3 and ck.state.episode_cap == 57
    assert ck.counters == {"timesteps": 5} and ck.spec_toml == "name = 'x'\n"


def test_policy_arrays_are_deflated_and_checkpoints_of_np_savez_still_load(tmp_path):
    """A VBN batch of frames (mostly one background value) is deflated; the θ-sized vectors are
    stored; the bytes depend on the contents only; a file in np.savez's layout (every member
    stored, as checkpoints were written before) loads to the same state."""
    rng = np.random.default_rng(0)
    frames = np.zeros((16, 4, 84, 84), np.float32)
    frames[:, :, 30:40, 40:42] = rng.integers(0, 256, (16, 4, 10, 2)) / np.float32(255.0)
    data = checkpoint.encode(state(), {}, "", {"reference_batch": frames})
    assert data == checkpoint.encode(state(), {}, "", {"reference_batch": frames})
    members = {i.filename: i for i in zipfile.ZipFile(io.BytesIO(data)).infolist()}
    batch = members["policy_reference_batch.npy"]
    assert batch.compress_type == zipfile.ZIP_DEFLATED and batch.compress_size < frames.nbytes / 20
    assert members["theta_d.npy"].compress_type == zipfile.ZIP_STORED
    path = tmp_path / "ckpt-00000003.npz"
    path.write_bytes(data)
    ck = checkpoint.load(path)
    assert np.array_equal(ck.reference_batch, frames)
    with np.load(path) as z:  # re-written as np.savez writes: all members stored
        arrays = {k: z[k] for k in z.files}
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    assert all(i.compress_type == zipfile.ZIP_STORED for i in zipfile.ZipFile(old).infolist())
    ck_old = checkpoint.load(old)
    assert np.array_equal(ck_old.reference_batch, frames)
    assert np.array_equal(ck_old.state.theta_d, ck.state.theta_d) and ck_old.counters == {}


def test_keeps_the_last_k(tmp_path):
    store = checkpoint.CheckpointStore(tmp_path, keep=2)
    for it in range(1, 5):
        store.save(state(it), {}, "")
    assert [p.name for p in store.periodic()] == ["ckpt-00000003.npz", "ckpt-00000004.npz"]


def test_altered_or_truncated_file_is_detected_and_skipped(tmp_path):
    store = checkpoint.CheckpointStore(tmp_path, keep=5)
    store.save(state(1), {}, "")
    newest = store.save(state(2), {}, "")
    data = bytearray(newest.read_bytes())
    tampered = checkpoint.encode(ESState(state(2).theta_d + 1, *list(vars(state(2)).values())[1:]),
                                 {}, "")
    # swap θ's bytes while keeping the old metadata: the checksum must catch it
    with zipfile.ZipFile(io.BytesIO(tampered)) as z, zipfile.ZipFile(io.BytesIO(bytes(data))) as o:
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w") as w:
            for name in o.namelist():
                w.writestr(name, z.read(name) if name == "theta_d.npy" else o.read(name))
    newest.write_bytes(out.getvalue())
    with pytest.raises(CheckpointError, match="checksum"):
        checkpoint.load(newest)
    warnings = []
    assert store.latest(warnings.append).state.iteration == 1
    assert "ckpt-00000002.npz" in warnings[0]
    newest.write_bytes(bytes(data[: len(data) // 2]))
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        checkpoint.load(newest)


class _Boom:
    """Unpickling it creates the file `target`: proof that loading ran code."""

    def __init__(self, target):
        self.target = str(target)

    def __reduce__(self):
        return (open, (self.target, "w"))


def test_pickled_object_is_rejected_without_running_it(tmp_path):
    pwned = tmp_path / "escli-pwned"
    path = tmp_path / "ckpt-00000009.npz"
    np.savez(path, theta_d=np.array([_Boom(pwned)], dtype=object), meta=np.zeros(3, np.uint8))
    with pytest.raises(CheckpointError):
        checkpoint.load(path)
    bare = tmp_path / "bare.npz"
    bare.write_bytes(pickle.dumps(_Boom(pwned)))
    with pytest.raises(CheckpointError):
        checkpoint.load(bare)
    assert not pwned.exists()
    pickle.loads(bare.read_bytes())  # the payload is live: unpickling does create the file
    assert pwned.exists()


def test_failed_write_leaves_the_previous_file(tmp_path, monkeypatch):
    store = checkpoint.CheckpointStore(tmp_path, keep=5)
    store.save(state(1), {}, "")

    def no_space(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(checkpoint.os, "fsync", no_space)
    with pytest.raises(OSError):
        store.save(state(2), {}, "")
    assert [p.name for p in tmp_path.iterdir()] == ["ckpt-00000001.npz"]
    assert store.latest().state.iteration == 1
