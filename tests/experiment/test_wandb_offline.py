"""``logger=wandb`` offline: a tiny run's scalars, validation table and episode video, read back
from the offline run on disk (no network, no wandb server).

wandb 0.31 has no Python reader of ``run-<id>.wandb`` any more (``wandb.sdk.internal.datastore``
is gone, ``wandb sync --view`` too): the file is a LevelDB log (7-byte header, 32 KiB blocks of
``crc32 | length | type | data`` chunks) of ``wandb.proto.wandb_internal_pb2.Record`` messages,
which :func:`read_records` decodes. Media land in the run's ``files/media/`` directory.
"""

from __future__ import annotations

import json
import struct
import time
import zlib
from pathlib import Path

import pytest

from shepherd.experiment.train_job import run

_BLOCK, _HEADER = 32768, 7
_FULL, _FIRST, _MIDDLE, _LAST = 1, 2, 3, 4


def read_records(path: Path) -> list:
    """Every record of an offline ``run-<id>.wandb`` file, checksums verified."""
    from wandb.proto import wandb_internal_pb2

    data = path.read_bytes()
    assert data[:4] == b":W&B", "a wandb transaction log"
    records, pos, pending = [], _HEADER, b""
    while pos + _HEADER <= len(data):
        if _BLOCK - pos % _BLOCK < _HEADER:  # block trailer: too short for a chunk header
            pos += _BLOCK - pos % _BLOCK
            continue
        crc, length, kind = struct.unpack("<IHB", data[pos:pos + _HEADER])
        if pos + _HEADER + length > len(data):  # a tail still being written
            break
        chunk = data[pos + _HEADER:pos + _HEADER + length]
        pos += _HEADER + length
        if kind == 0 and length == 0:  # zero padding
            continue
        assert crc == zlib.crc32(chunk, zlib.crc32(bytes([kind]))) & 0xFFFFFFFF, f"bad checksum at {pos}"
        pending = chunk if kind in (_FULL, _FIRST) else pending + chunk
        if kind in (_FULL, _LAST):
            record = wandb_internal_pb2.Record()
            record.ParseFromString(pending)
            records.append(record)
    return records


def read_finished_run(path: Path, timeout: float = 30.0) -> list:
    """The records of ``path`` once its ``exit`` record is on disk (wandb-core may still be
    flushing the file when ``run.finish()`` returns)."""
    deadline = time.monotonic() + timeout
    while True:
        records = read_records(path)
        if any(r.WhichOneof("record_type") == "exit" for r in records):
            return records
        assert time.monotonic() < deadline, f"no exit record in {path} after {timeout} s ({len(records)} records)"
        time.sleep(0.1)


def history(records: list) -> dict[int, dict]:
    """step -> {key: value} over the history records (values decoded from JSON)."""
    out: dict[int, dict] = {}
    for r in records:
        if r.WhichOneof("record_type") == "history":
            row = out.setdefault(int(r.history.step.num), {})
            for item in r.history.item:
                row[item.key or "/".join(item.nested_key)] = json.loads(item.value_json)
    return out


@pytest.mark.slow  # a training run with the wandb logger
def test_wandb_offline_run_holds_scalars_validation_table_and_video(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                   train_cfg, read_csv) -> None:
    for var in ("WANDB_DIR", "WANDB_CACHE_DIR", "WANDB_CONFIG_DIR", "WANDB_DATA_DIR", "WANDB_ARTIFACT_DIR"):
        monkeypatch.setenv(var, str(tmp_path / "wandb_home"))
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    run_dir = tmp_path / "run"
    # 2 iterations of 128 frames, validated after each
    summary = run(train_cfg("ppo", "logger=wandb", "algo.total_frames=256"), run_dir)
    progress, validation = read_csv(run_dir / "progress.csv"), read_csv(run_dir / "validation.csv")
    assert len(progress) == summary["iterations"] == 2 and len(validation) == 2

    runs = list((run_dir / "wandb").glob("offline-run-*"))
    assert len(runs) == 1, "one offline wandb run in the run directory"
    (log_file,) = runs[0].glob("run-*.wandb")
    records = read_finished_run(log_file)
    kinds = {r.WhichOneof("record_type") for r in records}
    assert {"run", "history", "exit"} <= kinds, kinds
    steps = history(records)
    assert {int(r["frames"]) for r in progress} <= set(steps), f"history steps {sorted(steps)}"

    # scalars: each progress.csv row at step = frames, with the same values
    for row in progress:
        logged = steps[int(row["frames"])]
        assert {"iteration", "fps", "update_s"} <= set(logged), sorted(logged)
        assert logged["iteration"] == int(row["iteration"])
        assert logged["fps"] == pytest.approx(float(row["fps"]))
        assert logged["update_s"] == pytest.approx(float(row["update_s"]))
    # each validation as scalars at its own step
    for row in validation:
        assert steps[int(row["frames"])]["validation/success_rate"] == pytest.approx(float(row["success_rate"]))
        assert steps[int(row["frames"])]["validation/episodes"] == int(row["episodes"])

    # the validation table: a table file with validation.csv's columns and rows
    last = steps[max(steps)]
    assert last.get("validation_table/_type") == "table-file", sorted(last)
    table = json.loads((runs[0] / "files" / last["validation_table/path"]).read_text())
    assert table["columns"] == list(validation[0].keys())
    assert len(table["data"]) == len(validation)
    col = table["columns"].index("frames")
    assert [r[col] for r in table["data"]] == [int(r["frames"]) for r in validation]

    # the episode video: a GIF (Pillow, no ffmpeg), the same bytes as the run's episode.gif
    assert last.get("episode/_type") == "video-file", sorted(last)
    video = runs[0] / "files" / last["episode/path"]
    assert video.suffix == ".gif" and video.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert video.read_bytes() == (run_dir / "episode.gif").read_bytes()
