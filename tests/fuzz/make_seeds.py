#!/usr/bin/python3
"""Writes the seed corpora of the fuzz targets (tests/fuzz/<target>/corpus).

A few small, valid (and a few nearly valid) inputs per target, in each target's input format
(see the comment at the top of tests/fuzz/<target>_fuzzer.cc): the fuzzer mutates from these.
Deterministic; rerun after a format change and commit the result.

usage: /usr/bin/python3 tests/fuzz/make_seeds.py   (needs protoc and Debian's python3-protobuf)
"""
import gzip
import hashlib
import importlib
import json
import math
import os
import struct
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OUT = os.path.join(ROOT, "tests", "fuzz")


def write(target, name, data):
    d = os.path.join(OUT, target, "corpus")
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def safetensors(tensors, metadata):
    """tensors: name -> (dtype, shape, raw bytes)."""
    header, body = {}, b""
    if metadata:
        header["__metadata__"] = metadata
    for name in sorted(tensors):
        dtype, shape, raw = tensors[name]
        header[name] = {"dtype": dtype, "shape": shape,
                        "data_offsets": [len(body), len(body) + len(raw)]}
        body += raw
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + body


def read_safetensors(path):
    with open(path, "rb") as f:
        b = f.read()
    n = struct.unpack("<Q", b[:8])[0]
    header = json.loads(b[8:8 + n])
    data = b[8 + n:]
    meta = header.pop("__metadata__", {})
    return {k: (v["shape"], data[v["data_offsets"][0]:v["data_offsets"][1]])
            for k, v in header.items()}, meta


def f32(values):
    return struct.pack("<%df" % len(values), *values)


def safetensors_seeds():
    write("safetensors", "constant_velocity", safetensors({}, {"architecture": "constant_velocity",
                                                               "units": "ft"}))
    # The shipped vanilla_lstm in BF16 (the upper half of each F32): half the size, still a
    # model that passes every check, so mutations reach the forward pass.
    tensors, _ = read_safetensors(os.path.join(ROOT, "models", "vanilla_lstm_us101.safetensors"))
    bf16 = {}
    for name, (shape, raw) in tensors.items():
        words = struct.unpack("<%dI" % (len(raw) // 4), raw)
        bf16[name] = ("BF16", shape, struct.pack("<%dH" % len(words), *(w >> 16 for w in words)))
    write("safetensors", "vanilla_lstm_bf16",
          safetensors(bf16, {"architecture": "vanilla_lstm", "units": "ft"}))
    write("safetensors", "dtypes", safetensors({
        "a": ("F32", [2, 2], f32([1, -2, 3.5, 0])),
        "b": ("F64", [3], struct.pack("<3d", 1e300, -1e-300, 2.5)),
        "c": ("F16", [4], struct.pack("<4H", 0x3c00, 0x0001, 0x7c00, 0xfe00)),
        "d": ("BF16", [1, 2], struct.pack("<2H", 0x3f80, 0x7fc0)),
        "e": ("F32", [], f32([7])),
        "f": ("F32", [0, 3], b""),
    }, {"architecture": "cnn_lstm", "note": "not a model"}))
    # Past the bounds the fuzzer also parses with (a 512-byte header of 48 values): accepted
    # only under the defaults. And one level deeper than a header nests.
    write("safetensors", "many_values", safetensors(
        {"a": ("F32", [1], f32([1]))}, {"k%02d" % i: "v" for i in range(50)}))
    deep = b'{"a":{"dtype":"F32","shape":[[1]],"data_offsets":[0,4]}}'
    write("safetensors", "too_deep", struct.pack("<Q", len(deep)) + deep + f32([1]))


NGSIM_COLUMNS = ["Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
                 "Global_X", "Global_Y", "v_Length", "v_Width", "v_Class", "v_Vel", "v_Acc",
                 "Lane_ID", "Preceding", "Following", "Space_Headway", "Time_Headway"]
COMBINED_COLUMNS = NGSIM_COLUMNS[:14] + ["O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction",
                                         "Movement"] + NGSIM_COLUMNS[14:] + ["Location"]


def ngsim_rows(vehicles=3, frames=6, start_ms=1118846980200, first_frame=10):
    """Three vehicles in lanes 1-3, 10 Hz: the 18 standard columns as strings."""
    rows = []
    for v in range(1, vehicles + 1):
        for k in range(frames):
            f = first_frame + k
            rows.append([str(v), str(f), str(frames), str(start_ms + 100 * f),
                         "%.3f" % (6 + 12 * (v - 1)), "%.3f" % (100 + 40 * v + 5.5 * k),
                         "6042842.1", "2133100.5", "14.5", "6.0", "2", "55.00", "0.00",
                         str(v), str(v + 1 if v < vehicles else 0), str(v - 1), "40.00", "0.73"])
    return rows


def ngsim_seeds():
    rows = ngsim_rows()
    text = "\n".join("  ".join(r) for r in rows) + "\n"
    write("ngsim", "text", b"\x00" + text.encode())
    broken = rows[:4] + [rows[4][:10]] + rows[5:]  # a short row drops vehicle 1
    write("ngsim", "text_broken", b"\x00" + ("\n".join("\t".join(r) for r in broken)).encode())
    old = ["Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
           "Global_X", "Global_Y", "v_Len", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID",
           "Preceeding", "Following", "Space_Hdwy", "Time_Hdwy"]
    period = ",".join(old) + "\r\n" + "\r\n".join(",".join(r) for r in rows) + "\r\n"
    write("ngsim", "period_csv_strict", b"\x01" + period.encode())
    combined = [",".join(COMBINED_COLUMNS)]
    for r, location in [(r, "us-101") for r in rows] + \
                       [(r, "us-80") for r in ngsim_rows(2, 3)] + \
                       [(r, "us-101") for r in ngsim_rows(2, 4, start_ms=1118848075000)]:
        combined.append(",".join(r[:14] + ["101", "201", "0", "0", "2", "1"] + r[14:] +
                                 [location]))
    combined_text = ("\n".join(combined) + "\n").encode()
    write("ngsim", "combined_csv", b"\x00" + combined_text)
    write("ngsim", "combined_csv_us80", b"\x02" + combined_text)
    write("ngsim", "combined_csv_gz", b"\x00" + gzip.compress(combined_text, mtime=0))
    # Two gzip members, as `cat a.gz b.gz` makes.
    write("ngsim", "text_two_members_gz", b"\x00" + gzip.compress(text[:200].encode(), mtime=0) +
          gzip.compress(text[200:].encode(), mtime=0))


def sumo_fcd_text(vehicles=3, steps=6, start_step=0):
    """FCD as sumo --fcd-output writes it: every 0.1 s step, vehicles in lanes below y = 0."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<!-- generated by make_seeds.py -->",
             '<fcd-export xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">']
    for k in range(start_step, start_step + steps):
        lines.append(f'    <timestep time="{k / 10:.2f}">')
        for v in range(vehicles):
            lines.append(f'        <vehicle id="flow.{v}" x="{10 * v + 3.1 * k:.2f}" '
                         f'y="{-1.6 - 3.2 * (v % 3):.2f}" angle="90.00" type="DEFAULT_VEHTYPE" '
                         f'speed="31.00" pos="{10 * v + 3.1 * k:.2f}" lane="main_{2 - v % 3}" '
                         'slope="0.00"/>')
        lines.append("    </timestep>")
    lines.append("</fcd-export>")
    return "\n".join(lines) + "\n"


def sumo_fcd_seeds():
    text = sumo_fcd_text()
    write("sumo_fcd", "fcd", b"\x00" + text.encode())
    write("sumo_fcd", "fcd_strict_narrow_lanes", b"\x03" + text.encode())
    write("sumo_fcd", "fcd_gz", b"\x00" + gzip.compress(text.encode(), mtime=0))
    broken = text.replace('<vehicle id="flow.1" x="13.10"', '<vehicle id="flow.1" x="nan"')
    broken = broken.replace('<timestep time="0.40">', '<timestep time="0.40">\n        '
                            '<vehicle id="flow.2" x="1" y="0.5"/>')
    write("sumo_fcd", "fcd_problems", b"\x00" + broken.encode())
    write("sumo_fcd", "fcd_two_members_gz", b"\x00" + gzip.compress(text[:300].encode(), mtime=0)
          + gzip.compress(text[300:].encode(), mtime=0))
    # At and past the reader's bounds: elements 8 deep (read) and 9 (refused), a gzip of 100,000
    # levels; a tag of 1 MiB across expat's 1 MiB pieces (read) and a comment of 3 MiB (refused),
    # gzip to keep the seeds small; an entity declaration (refused).
    vehicle = '<vehicle id="flow.0" x="0.00" y="-1.60"'
    write("sumo_fcd", "fcd_depth_8", b"\x00" + text.replace(
        vehicle + ' angle', vehicle + '><b><c><d><e><f/></e></d></c></b></vehicle><vehicle id="x" '
        'x="0" y="-1" angle', 1).encode())
    write("sumo_fcd", "fcd_depth_9", b"\x00" + text.replace(
        vehicle + ' angle', vehicle + '><b><c><d><e><f><g/></f></e></d></c></b></vehicle><vehicle '
        'id="x" x="0" y="-1" angle', 1).encode())
    deep = "<fcd-export>" + "<a>" * 100000 + "</a>" * 100000 + "</fcd-export>\n"
    write("sumo_fcd", "fcd_depth_100000_gz", b"\x00" + gzip.compress(deep.encode(), mtime=0))
    mib = 1 << 20
    head = '<fcd-export>\n<timestep time="0.00">\n<!--' + " " * (mib // 2) + "-->\n"
    tag = '<vehicle id="a" x="1" y="-1" pad="'
    tag += "x" * (mib - len(tag) - 3) + '"/>'
    tail = "\n</timestep>\n</fcd-export>\n"
    write("sumo_fcd", "fcd_token_1mib_gz", b"\x00" + gzip.compress((head + tag + tail).encode(),
                                                                  mtime=0))
    comment = "<!--" + "x" * (3 * mib) + "-->"
    write("sumo_fcd", "fcd_token_3mib_gz", b"\x00" + gzip.compress((head + comment + tail).encode(),
                                                                  mtime=0))
    write("sumo_fcd", "fcd_entity", b"\x00" + text.replace(
        "<fcd-export", '<!DOCTYPE fcd-export [<!ENTITY e "flow.0">]>\n<fcd-export', 1).replace(
        'id="flow.0"', 'id="&e;"').encode())


def dataset_file(pieces, with_pieces_sha256, checksum):
    body = b""
    for p in pieces:
        body += struct.pack("<15i", p["source"], 0, p["vehicle"], p["frame"], -1, p["split"],
                            *range(p["vehicle"], p["vehicle"] + 9))
    for p in pieces:
        body += f32([math.sin(i) * 50 for i in range(288)])
    for p in pieces:
        body += f32([i * 3.0 for i in range(20)])
    train = sum(1 for p in pieces if p["split"] == 0)
    header = {"format": "trajpred-dataset", "version": 1, "pieces": len(pieces), "train": train,
              "test": len(pieces) - train, "scene_floats": 288, "future_floats": 20, "units": "ft",
              "sources": [{"path": "us101.csv", "sha256": "ab" * 32}],
              "options": {"egos": "all", "split": "vehicle", "seed": "1"}}
    if with_pieces_sha256:
        header["pieces_sha256"] = hashlib.sha256(body).hexdigest()
    text = json.dumps(header).encode()
    out = b"TRAJPDS\n" + struct.pack("<IIQ", 1, 0, len(text)) + text + body
    return out + hashlib.sha256(out).hexdigest().encode() if checksum else out


def dataset_seeds():
    two = [{"source": 0, "vehicle": 20, "frame": 200, "split": 0},
           {"source": 0, "vehicle": 31, "frame": 250, "split": 1}]
    # Odd first byte: the target appends the checksum, so mutations of the body still parse.
    write("dataset", "two_pieces", b"\x01" + dataset_file(two, False, checksum=False))
    write("dataset", "two_pieces_sha", b"\x01" + dataset_file(two, True, checksum=False))
    write("dataset", "empty", b"\x01" + dataset_file([], True, checksum=False))
    write("dataset", "whole_file", b"\x00" + dataset_file(two[:1], True, checksum=True))


def checkpoint_seeds():
    meta = {"kind": "trajpred training checkpoint", "adam_steps": "120",
            "history": "1,0.5,2.25;2,0.25,2.5,1,2,3,4,5", "arch": "constant_velocity",
            "seed": "1", "batch": "8", "lr": "0.001", "dataset_sha256": "cd" * 32}
    # The first byte indexes AllArchitectures(): 4 is constant_velocity, 3 vanilla_lstm.
    write("checkpoint", "constant_velocity", b"\x04" + safetensors({}, meta))
    write("checkpoint", "no_history", b"\x04" + safetensors({}, dict(meta, history="")))
    tensors, _ = read_safetensors(os.path.join(ROOT, "models", "vanilla_lstm_us101.safetensors"))
    small = {}
    for prefix in ("param/", "adam_m/", "adam_v/"):
        for name in tensors:
            small[prefix + name] = ("F32", [1], f32([0.5]))  # right names, wrong sizes
    write("checkpoint", "vanilla_lstm_wrong_sizes",
          b"\x03" + safetensors(small, dict(meta, arch="vanilla_lstm")))


def load_protos(tmp):
    proto_dir = os.path.join(ROOT, "proto")
    subprocess.run(["protoc", "--python_out=" + tmp, "-I" + proto_dir,
                    os.path.join(proto_dir, "trajpred", "v1", "trajpred.proto"),
                    os.path.join(proto_dir, "trajpred", "v1", "stream.proto")], check=True)
    sys.path.insert(0, tmp)
    return (importlib.import_module("trajpred.v1.trajpred_pb2"),
            importlib.import_module("trajpred.v1.stream_pb2"))


def scene_message(pb, tracks):
    s = pb.Scene()
    for track in tracks:
        t = s.tracks.add()
        for x, y in track:
            p = t.points.add()
            p.x, p.y = x, y
    return s


def predict_seeds(pb):
    with open(os.path.join(ROOT, "examples", "scene.json")) as f:
        tracks = json.load(f)["tracks"]
    scene = scene_message(pb, tracks)
    # First byte: bit 0 batch, bits 1-2 the model (0 constant velocity, 1 cnn_lstm, 2 vanilla).
    for model, byte in (("cv", 0), ("cnn_lstm", 2), ("vanilla_lstm", 4)):
        write("predict", "predict_" + model,
              bytes([byte]) + pb.PredictRequest(scene=scene, model="").SerializeToString())
    nan = scene_message(pb, tracks)
    nan.tracks[2].points[7].x = float("nan")
    far = scene_message(pb, tracks)
    far.tracks[0].points[0].y = 5000.0
    short = scene_message(pb, tracks[:8])
    batch = pb.BatchPredictRequest(model="cnn_lstm")
    for s in (scene, nan, far, short, scene):
        batch.scenes.add().CopyFrom(s)
    write("predict", "batch_cnn_lstm", b"\x03" + batch.SerializeToString())
    write("predict", "batch_cv", b"\x01" + batch.SerializeToString())
    # The packed form: [n, 9, 16, 2] little-endian float64.
    def packed(scenes):
        xy = b"".join(struct.pack("<d", v) for s in scenes for t in s for p in t for v in p)
        return pb.PackedScenes(count=len(scenes), xy=xy)
    bad_tracks = [list(map(list, t)) for t in tracks]
    bad_tracks[2][7][0] = float("nan")
    write("predict", "packed_cnn_lstm",
          b"\x02" + pb.PredictRequest(packed_scene=packed([tracks])).SerializeToString())
    write("predict", "packed_batch_cnn_lstm",
          b"\x03" + pb.BatchPredictRequest(packed_scenes=packed([tracks, bad_tracks, tracks]),
                                           packed_response=True).SerializeToString())
    # Empty slots: tracks without points (the left lane; then the ego too), and packed masks
    # (little-endian uint32, bit s = track s) with the left lane's bits clear, then the ego's.
    left_empty = scene_message(pb, [[] if s < 3 else t for s, t in enumerate(tracks)])
    no_ego = scene_message(pb, [[] if s == 4 else t for s, t in enumerate(tracks)])
    batch = pb.BatchPredictRequest(model="cnn_lstm")
    for s in (left_empty, scene, no_ego):
        batch.scenes.add().CopyFrom(s)
    write("predict", "empty_slots_batch_cnn_lstm", b"\x03" + batch.SerializeToString())
    write("predict", "empty_slots_vanilla",
          b"\x04" + pb.PredictRequest(scene=left_empty).SerializeToString())
    masked = packed([tracks, tracks, tracks])
    masked.slot_masks = struct.pack("<III", 0x1F8, 0x1FF, 0x1EF)
    write("predict", "packed_slot_masks_cnn_lstm",
          b"\x03" + pb.BatchPredictRequest(packed_scenes=masked).SerializeToString())


def stream_frames(spb, frames, step_us, lanes=3, per_lane=3, start_us=1_700_000_000_000_000):
    out = []
    for k in range(frames):
        f = spb.SceneFrame(frame_id=k + 1, time_us=start_us + k * step_us)
        for lane in range(1, lanes + 1):
            for j in range(per_lane):
                v = f.vehicles.add()
                v.id = 10 * lane + j
                v.lane = lane
                v.x = 3.7 * lane + 0.01 * k
                v.y = 30.0 * j + 25.0 * k * step_us / 1e6 + lane
        out.append(spb.StreamRequest(frame=f))
    return out


def length_prefixed(messages):
    out = b""
    for m in messages:
        b = m.SerializeToString()
        out += struct.pack("<H", len(b)) + b
    return out


def stream_seeds(spb):
    config = spb.StreamRequest(config=spb.StreamConfig(model="cnn_lstm",
                                                       fallback_model="constant_velocity"))
    # 3.1 s at 10 Hz: the middle vehicle's neighbourhood is complete in the last frame.
    write("stream", "ten_hz", b"\x00" + length_prefixed([config] + stream_frames(spb, 32, 100_000)))
    write("stream", "five_hz_small_limits", b"\x01" + length_prefixed(stream_frames(spb, 17, 200_000)))
    bad = stream_frames(spb, 6, 100_000)
    bad[2].frame.time_us = bad[1].frame.time_us  # a repeated time
    bad[3].frame.vehicles[1].id = bad[3].frame.vehicles[0].id  # a repeated id
    bad[4].frame.vehicles[0].x = float("nan")
    write("stream", "bad_frames", b"\x04" + length_prefixed(bad))
    # The packed form: [n, 2] little-endian int32 (id, lane) and [n, 2] float64 (x, y).
    packed = stream_frames(spb, 32, 100_000)
    for r in packed:
        vs = list(r.frame.vehicles)
        del r.frame.vehicles[:]
        r.frame.packed_vehicles.count = len(vs)
        r.frame.packed_vehicles.id_lane = b"".join(struct.pack("<ii", v.id, v.lane) for v in vs)
        r.frame.packed_vehicles.xy = b"".join(struct.pack("<dd", v.x, v.y) for v in vs)
    write("stream", "packed_ten_hz", b"\x00" + length_prefixed(packed))
    # A vehicle that joins 1 s before the end: a neighbour with a short history, and an ego
    # without its own.
    late = stream_frames(spb, 32, 100_000)
    for r in late[:22]:
        kept = [v for v in r.frame.vehicles if v.id != 22]
        del r.frame.vehicles[:]
        r.frame.vehicles.extend(kept)
    write("stream", "late_vehicle", b"\x00" + length_prefixed(late))


def scene_json_seeds():
    with open(os.path.join(ROOT, "examples", "scene.json"), "rb") as f:
        example = f.read()
    write("scene_json", "example", example)
    tracks = json.loads(example)["tracks"]
    write("scene_json", "batch", json.dumps({"scenes": [{"tracks": tracks}, tracks]}))
    write("scene_json", "bare_tracks", json.dumps(tracks[:8]))
    write("scene_json", "bad_point", json.dumps({"tracks": [[[1, 2], [3]]]}))


def flagfile_seeds():
    # The first byte: bit 0 gives --fuzz_list=a on the command line too.
    write("flagfile", "every_kind", b"\x00# a comment\n\n  --fuzz_count=5\n--fuzz_switch\n"
          b"--nofuzz_switch\n--fuzz_wait=250ms\n--fuzz_list=a,b\n-fuzz_text=--x\n")
    write("flagfile", "list_twice", b"\x01--fuzz_list=b\n")
    write("flagfile", "nested", b"\x00--fuzz_count=1\n--flagfile=/dev/null\n")
    write("flagfile", "bad_lines", b"\x00--fuzz_count=abc\nin.csv\n--fuzz_other=x\n--undefok\n")


def main():
    safetensors_seeds()
    ngsim_seeds()
    sumo_fcd_seeds()
    dataset_seeds()
    checkpoint_seeds()
    with tempfile.TemporaryDirectory() as tmp:
        pb, spb = load_protos(tmp)
        predict_seeds(pb)
        stream_seeds(spb)
    scene_json_seeds()
    flagfile_seeds()


if __name__ == "__main__":
    main()
