"""Writes parity fixtures between trajpred_ref (PyTorch) and the C++ core.

  make_parity_case.py torch-models DIR BATCH SEED ARCH...
      for each ARCH (seeded by SEED and its position in the list) and each VARIANT of
      weights, "default" (PyTorch-default initialisation, whose futures are tenths of a foot and
      barely depend on the scene) and "scaled" (the same with emb.weight / 30 and out × 30, so
      that futures are feet and a wrong gate, slot or kernel order moves them by many times the
      tolerance):
      DIR/ARCH.VARIANT.safetensors   state_dict() saved with save_safetensors
                                     (metadata architecture, units=ft, source, seed)
      DIR/ARCH.VARIANT.tensors.json  {name: {"shape": [...], "sha256": hex of the F32 bytes}},
                                     to check that the C++ reader keeps every value unchanged
      DIR/ARCH.VARIANT.futures.f32   PyTorch's futures, (BATCH, 10, 2) little-endian float32
      DIR/ARCH.scenes.f32            BATCH plausible scenes, (BATCH, 9, 16, 2) float32
      DIR/ARCH.masks.u16             BATCH slot masks, little-endian uint16 (bit s = slot s
                                     present), scene s with s mod 9 of its neighbours empty
      DIR/ARCH.masked_scenes.f32     the scenes with every empty slot's history set to NaN
      DIR/ARCH.VARIANT.masked_futures.f32   PyTorch's futures for the masked scenes

  make_parity_case.py torch-predict MODEL SCENES FUTURES [MODEL SCENES FUTURES ...]
      Loads a weights file (e.g. written by the C++ core) into TrajPred with load_state_dict
      (strict: names and shapes must match exactly) and writes its futures for SCENES.

  make_parity_case.py torch-predict-masked MODEL SCENES MASKS FUTURES [...]
      The same with the scenes' slot masks (MASKS as ARCH.masks.u16 above).

Both take many cases per call because importing torch costs about a second.
Exits with 77 when torch cannot be imported, so that the caller can skip rather than fail.
"""
import hashlib
import json
import os
import sys

try:
    import torch
except ImportError:
    sys.exit(77)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trajpred_ref as ref  # noqa: E402

SCENE_SHAPE = (9, 16, 2)


def _write_f32(path, tensor):
    with open(path, "wb") as f:
        f.write(tensor.detach().to(torch.float32).contiguous().numpy().astype("<f4").tobytes())


def _read_scenes(path):
    with open(path, "rb") as f:
        raw = bytearray(f.read())
    return torch.frombuffer(raw, dtype=torch.float32).reshape(-1, *SCENE_SHAPE)


def _write_masks(path, masks):
    with open(path, "wb") as f:
        f.write(ref.masks_to_bits(masks).numpy().astype("<u2").tobytes())


def _read_masks(path):
    with open(path, "rb") as f:
        raw = bytearray(f.read())
    return ref.masks_from_bits(torch.frombuffer(raw, dtype=torch.int16).to(torch.int64) & 0xFFFF)


def plausible_masks(batch, generator):
    """(batch, 9) bool: scene s has s mod 9 of its eight neighbours empty, which ones drawn."""
    neighbours = torch.tensor([s for s in range(9) if s != ref.EGO_SLOT])
    masks = torch.ones(batch, 9, dtype=torch.bool)
    for s in range(batch):
        empty = neighbours[torch.randperm(8, generator=generator)[:s % 9]]
        masks[s, empty] = False
    return masks


def _predict(arch, model, scenes, masks=None):
    with torch.no_grad():
        if arch == "constant_velocity":
            return ref.constant_velocity(scenes)
        return model(scenes, masks)


def _scaled(model):
    with torch.no_grad():
        model.emb.weight.mul_(1.0 / 30.0)
        model.out.weight.mul_(30.0)
        model.out.bias.mul_(30.0)
    return model


def torch_model(arch, batch, seed, out_dir):
    scenes = ref.plausible_scenes(batch, torch.Generator().manual_seed(seed + 1))
    _write_f32(os.path.join(out_dir, f"{arch}.scenes.f32"), scenes)
    masks = plausible_masks(batch, torch.Generator().manual_seed(seed + 2))
    masked_scenes = scenes.clone()
    masked_scenes[~masks] = float("nan")
    _write_masks(os.path.join(out_dir, f"{arch}.masks.u16"), masks)
    _write_f32(os.path.join(out_dir, f"{arch}.masked_scenes.f32"), masked_scenes)
    for variant in ("default", "scaled"):
        torch.manual_seed(seed)
        model = None
        if arch != "constant_velocity":
            model = ref.TrajPred(arch).eval()
            if variant == "scaled":
                _scaled(model)
        state = {} if model is None else model.state_dict()
        stem = os.path.join(out_dir, f"{arch}.{variant}")
        meta = {"architecture": arch, "units": "ft", "source": "make_parity_case.py",
                "seed": seed, "variant": variant}
        ref.save_safetensors(stem + ".safetensors", state, meta)
        manifest = {
            name: {"shape": list(t.shape),
                   "sha256": hashlib.sha256(t.detach().contiguous().numpy().astype("<f4")
                                            .tobytes()).hexdigest()}
            for name, t in state.items()}
        with open(stem + ".tensors.json", "w") as f:
            json.dump(manifest, f)
        _write_f32(stem + ".futures.f32", _predict(arch, model, scenes))
        _write_f32(stem + ".masked_futures.f32", _predict(arch, model, masked_scenes, masks))


def torch_predict(model_path, scenes_path, futures_path, masks_path=None):
    tensors, meta = ref.load_safetensors(model_path)
    arch = meta["architecture"]
    model = None
    if arch != "constant_velocity":
        model = ref.TrajPred(arch).eval()
        model.load_state_dict(tensors, strict=True)
    masks = None if masks_path is None else _read_masks(masks_path)
    _write_f32(futures_path, _predict(arch, model, _read_scenes(scenes_path), masks))


def main(argv):
    if len(argv) >= 6 and argv[1] == "torch-models":
        for k, arch in enumerate(argv[5:]):
            torch_model(arch, int(argv[3]), int(argv[4]) + 1000 * k, argv[2])
    elif len(argv) >= 5 and (len(argv) - 2) % 3 == 0 and argv[1] == "torch-predict":
        for k in range(2, len(argv), 3):
            torch_predict(*argv[k:k + 3])
    elif len(argv) >= 6 and (len(argv) - 2) % 4 == 0 and argv[1] == "torch-predict-masked":
        for k in range(2, len(argv), 4):
            model, scenes, masks, futures = argv[k:k + 4]
            torch_predict(model, scenes, futures, masks)
    else:
        sys.stderr.write(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
