#!/usr/bin/python3
"""One Markdown table from several `trajpred crossval --crossval_json` files.

    scripts/crossval_table.py [--extra_label "free flow 5 s"] LABEL=FILE.json[:MODEL,...] ...

Each argument is a row group: LABEL names the arm (e.g. "real only", "sim S → fine-tuned"),
FILE its crossval JSON, MODEL the rows to take from it (default: every model of the file). A row
is the mean ± sample sd over the folds per horizon, as crossval prints them, plus the protocol,
the folds' training pieces, the 5 s mean of --extra_test's pieces when the file has it, and the
run's wall time, so that arms run separately (one architecture per --init) read as one table.
Refuses files that are not of the same dataset (its SHA-256), fold count and fold seed: their
rows would not be on the same pieces.
"""
import argparse
import json
import sys


def cell(mean, sd):
    return f"{mean:.2f} ± {sd:.2f}"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("rows", nargs="+", help="LABEL=FILE.json[:MODEL,...]")
    p.add_argument("--extra_label", default="extra test 5 s",
                   help="header of the --extra_test column")
    args = p.parse_args()
    same = None
    out = []
    for item in args.rows:
        if "=" not in item:
            sys.exit(f"crossval_table: '{item}' is not LABEL=FILE.json[:MODEL,...]")
        label, rest = item.split("=", 1)
        path, _, models = rest.partition(":")
        try:
            with open(path, encoding="utf-8") as f:
                run = json.load(f)
        except (OSError, ValueError) as e:
            sys.exit(f"crossval_table: {path}: {e}")
        key = (run["dataset_sha256"], run["folds"], run["fold_seed"])
        if same is None:
            same = (key, path)
        elif key != same[0]:
            sys.exit(f"crossval_table: {path} is not of the dataset, folds and fold seed of "
                     f"{same[1]}: its rows are on other pieces")
        wanted = models.split(",") if models else [m["model"] for m in run["models"]]
        extra = {m["model"]: m for m in run.get("extra_test", {}).get("models", [])}
        by_name = {m["model"]: m for m in run["models"]}
        for name in wanted:
            if name not in by_name:
                sys.exit(f"crossval_table: {path} has no model '{name}' "
                         f"(it has {', '.join(by_name)})")
            m = by_name[name]
            cells = [cell(m["mean_m"][h], m["sd_m"][h]) for h in range(5)]
            fitted = [f.get("train_pieces") for f in m["folds"]]
            if fitted[0] is None:
                fitted = "–"
            elif all(f.get("epochs_run") == 0 for f in m["folds"]):
                fitted = "none (--epochs 0)"
            else:
                fitted = f"{min(fitted)}–{max(fitted)}"
            x = extra.get(name)
            x = cell(x["mean_m"][4], x["sd_m"][4]) if x else "–"
            out.append(f"| {label} | {name} | {run['protocol']} | " + " | ".join(cells) +
                       f" | {x} | {fitted} | {run['wall_seconds']:.0f} |")
    print("| arm | model | protocol | 1 s | 2 s | 3 s | 4 s | 5 s | "
          f"{args.extra_label} | fitted pieces per fold | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(out))


if __name__ == "__main__":
    main()
