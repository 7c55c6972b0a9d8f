"""PyTorch reference of the five trajpred predictors (docs/MODEL.md), with the layer names the C++ core
reads, and a dependency-free safetensors writer and reader.

A model trained with this module saves its state_dict() straight into a file trajpred serves:

    model = TrajPred("cnn_lstm")
    save_safetensors("m.safetensors", model.state_dict(), {"architecture": "cnn_lstm", "units": "ft"})

Scenes are (batch, 9, 16, 2) ego-centred feet in slot order; futures (batch, 10, 2). Slot masks,
where given, are (batch, 9) bool, True where the slot holds a vehicle (the ego's always is): an
empty slot's history is not read, its encoder is not run, and its encoding is zero.
"""
import json
import struct

import torch
import torch.nn as nn
import torch.nn.functional as F

ARCHITECTURES = ["vanilla_lstm", "fc_lstm", "interaction_only", "cnn_lstm", "constant_velocity"]
EGO_SLOT = 4


def _act(x):
    return F.leaky_relu(x, 0.1)


class TrajPred(nn.Module):
    def __init__(self, arch):
        super().__init__()
        if arch not in ARCHITECTURES or arch == "constant_velocity":
            raise ValueError(f"not a neural architecture: {arch}")
        self.arch = arch
        self.all_slots = arch != "vanilla_lstm"
        self.ego_channel = arch != "interaction_only"
        self.cnn = arch in ("cnn_lstm", "interaction_only")
        self.fc = arch == "fc_lstm"
        self.emb = nn.Linear(2, 16)
        self.enc = nn.LSTM(16, 32)
        if self.ego_channel:
            self.fc_e = nn.Linear(32, 32)
        if self.cnn:
            self.conv1 = nn.Conv2d(32, 64, 2)
            self.conv2 = nn.Conv2d(64, 128, 2)
            self.fc_n = nn.Linear(128, 64)
        if self.fc:
            self.fc_i = nn.Linear(288, 128)
            self.fc_n = nn.Linear(128, 64)
        dec_in = (64 if (self.cnn or self.fc) else 0) + (32 if self.ego_channel else 0)
        self.dec = nn.LSTM(dec_in, 64)
        self.out = nn.Linear(64, 2)

    def forward(self, scenes, masks=None):
        batch = scenes.shape[0]
        hist = scenes if self.all_slots else scenes[:, EGO_SLOT:EGO_SLOT + 1]
        slots = hist.shape[1]
        sequences = hist.reshape(batch * slots, 16, 2)
        present = None
        if masks is not None and self.all_slots:
            if not bool(masks[:, EGO_SLOT].all()):
                raise ValueError("the ego slot is never empty")
            present = masks.reshape(batch * slots)
            sequences = sequences[present]  # the empty slots' histories are never looked at
        _, (h, _) = self.enc(_act(self.emb(sequences.transpose(0, 1))))  # (time, sequences, 2)
        h = h[0]  # the encodings: last hidden states
        if present is not None:
            encodings = torch.zeros(batch * slots, 32, dtype=h.dtype)
            encodings[present] = h  # an empty slot's encoding is zero
            h = encodings
        h = h.reshape(batch, slots, 32)
        parts = []
        if self.cnn or self.fc:
            enc = _act(h)
            if self.cnn:
                grid = enc.reshape(batch, 3, 3, 32).permute(0, 3, 1, 2)  # slot i -> (i//3, i%3)
                n = _act(self.conv2(_act(self.conv1(grid)))).reshape(batch, 128)
            else:
                n = _act(self.fc_i(enc.reshape(batch, 288)))
            parts.append(_act(self.fc_n(n)))
        if self.ego_channel:
            ego = h[:, EGO_SLOT] if self.all_slots else h[:, 0]
            parts.append(_act(self.fc_e(ego)))
        z = torch.cat(parts, dim=1)
        hd, _ = self.dec(z.unsqueeze(0).repeat(10, 1, 1))
        return self.out(hd).transpose(0, 1)


def masks_from_bits(bits):
    """(batch,) integer slot masks of trajpred (bit s = slot s present) → (batch, 9) bool."""
    return (bits.reshape(-1, 1).to(torch.int64) >> torch.arange(9)) & 1 == 1


def masks_to_bits(masks):
    """The inverse of masks_from_bits."""
    return (masks.to(torch.int64) << torch.arange(9)).sum(dim=1)


def constant_velocity(scenes):
    """The ego's last history step (0.2 s) held for 5 s, sampled every 0.5 s."""
    last = scenes[:, EGO_SLOT, -1]
    step = last - scenes[:, EGO_SLOT, -2]
    k = torch.arange(1, 11, dtype=scenes.dtype).reshape(1, 10, 1)
    return last.unsqueeze(1) + step.unsqueeze(1) * 2.5 * k


def paper_loss(pred, target):
    """The loss of docs/MODEL.md: 20·dx² + 0.5·dy², averaged over points and batch."""
    d = pred - target
    return (20.0 * d[..., 0] ** 2 + 0.5 * d[..., 1] ** 2).mean()


def save_safetensors(path, tensors, metadata=None):
    header = {}
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    blobs = []
    offset = 0
    for name in sorted(tensors):
        data = tensors[name].detach().to(torch.float32).contiguous().numpy().tobytes()
        header[name] = {"dtype": "F32", "shape": list(tensors[name].shape),
                        "data_offsets": [offset, offset + len(data)]}
        offset += len(data)
        blobs.append(data)
    text = json.dumps(header).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for blob in blobs:
            f.write(blob)


def load_safetensors(path):
    """F32 tensors and metadata of a file written by save_safetensors or trajpred."""
    with open(path, "rb") as f:
        raw = f.read()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    data = raw[8 + n:]
    metadata = header.pop("__metadata__", {})
    tensors = {}
    for name, entry in header.items():
        if entry["dtype"] != "F32":
            raise ValueError(f"{name}: dtype {entry['dtype']}")
        begin, end = entry["data_offsets"]
        flat = torch.frombuffer(bytearray(data[begin:end]), dtype=torch.float32)
        tensors[name] = flat.reshape(entry["shape"])
    return tensors, metadata


def plausible_scenes(batch, generator):
    """Random highway scenes, ego-centred feet: lanes ~12 ft apart, gaps 30–120 ft, 30–80 ft/s,
    small lateral drift, with noise."""
    g = generator
    slots = torch.arange(9)
    lane = (slots // 3 - 1).to(torch.float32)  # -1 left, 0 own, +1 right
    pos = (slots % 3 - 1).to(torch.float32)    # -1 following, 0 nearest/ego, +1 preceding
    x0 = lane.reshape(1, 9) * (12.0 + 0.5 * torch.randn(batch, 9, generator=g))
    y0 = pos.reshape(1, 9) * (30.0 + 90.0 * torch.rand(batch, 9, generator=g))
    x0[:, EGO_SLOT] = 0.0
    y0[:, EGO_SLOT] = 0.0
    speed = 30.0 + 50.0 * torch.rand(batch, 9, generator=g)
    drift = 2.0 * torch.randn(batch, 9, generator=g)
    ago = (15 - torch.arange(16, dtype=torch.float32)) * 0.2  # seconds before t
    x = x0.unsqueeze(2) - drift.unsqueeze(2) * ago.reshape(1, 1, 16)
    y = y0.unsqueeze(2) - speed.unsqueeze(2) * ago.reshape(1, 1, 16)
    noise = 0.05 * torch.randn(batch, 9, 16, 2, generator=g)
    return torch.stack([x, y], dim=3) + noise
