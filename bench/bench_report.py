"""The benchmark's targets and its printed report.

A target is a ratio of two fields of the results, or one field against a limit; each records the
paths of its parts, so that a reader (and tests/test_benchmark.py) can check it.
"""

from __future__ import annotations

import statistics

LATENCY_TARGET = 1.15  # VERGNet grasp path / GR-ConvNet, same run
DECODE_TARGET = 0.05  # decode + metric per image / VERGNet training step per image
LOADER_TARGET = 2.0  # loader images/s (most workers) / VERGNet training images/s
LOAD_TARGET = 2.0  # detect latency beside the CPU load / idle, default threads
COLD_TARGET_S = 2.0  # import vergnet.inference + GraspDetector.from_checkpoint (torch)


def lookup(results: dict, path: list[str]) -> float:
    node = results
    for key in path:
        node = node[key]
    return float(node)


def _check(value: float, op: str, threshold: float) -> bool:
    return value <= threshold if op == "<=" else value >= threshold


def ratio(results: dict, num: list[str], den: list[str], op: str, threshold: float, label: str):
    """A ratio whose parts are fields of ``results`` (their paths are recorded with it)."""
    a, b = lookup(results, num), lookup(results, den)
    value = a / b
    return {
        "label": label,
        "value": value,
        "numerator": a,
        "denominator": b,
        "numerator_path": num,
        "denominator_path": den,
        "target": f"{op} {threshold:g}",
        "pass": _check(value, op, threshold),
    }


def limit(results: dict, path: list[str], op: str, threshold: float, label: str) -> dict:
    """One field of ``results`` against an absolute limit."""
    value = lookup(results, path)
    return {
        "label": label,
        "value": value,
        "path": path,
        "target": f"{op} {threshold:g}",
        "pass": _check(value, op, threshold),
    }


def compute_ratios(results: dict, args) -> dict:
    """Every target whose parts were measured (``--sections`` may leave some out)."""
    ratios = {}
    for size, by_batch in results.get("inference", {}).items():
        for batch in by_batch:
            base = ["inference", size, batch]
            r = ratio(
                results,
                [*base, "vergnet", "median"],
                [*base, "grconvnet", "median"],
                "<=",
                LATENCY_TARGET,
                f"VERGNet grasp path / GR-ConvNet latency, {size} px, batch {batch} (same run)",
            )
            runs_v = by_batch[batch]["vergnet"]["runs"]
            runs_g = by_batch[batch]["grconvnet"]["runs"]
            # Same round, same background load: the quotient per round is the least noisy view.
            r["paired_median"] = statistics.median(v / g for v, g in zip(runs_v, runs_g))
            ratios[f"latency_{size}_b{batch}"] = r
    for scale, entry in results.get("train", {}).items():
        ratios[f"decode_vs_train_{scale}"] = ratio(
            results,
            ["decode_metric", scale, "ms_per_image", "median"],
            ["train", scale, "models", "vergnet+bfe", "ms_per_image", "median"],
            "<=",
            DECODE_TARGET,
            f"decode + metric / VERGNet+B_FE training step, per image, {entry['size']} px, "
            f"width {entry['width']:g}",
        )
    most = str(max(args.workers))
    for scale, entry in results.get("train", {}).items():
        size = str(entry["size"])
        if size not in results.get("data_loading", {}) or max(args.workers) == 0:
            continue
        ratios[f"loader_vs_train_{scale}"] = ratio(
            results,
            ["data_loading", size, most, "images_per_s", "median"],
            ["train", scale, "models", "vergnet+bfe", "images_per_s"],
            ">=",
            LOADER_TARGET,
            f"loader ({most} workers) / VERGNet+B_FE training images/s, {size} px, "
            f"width {entry['width']:g}",
        )
    robot = results.get("robot")
    if robot:
        procs = robot["load"]["busy_processes"]
        for backend in ("torch", "onnx"):
            r = ratio(
                results,
                ["robot", "latency_loaded", backend, "median"],
                ["robot", "latency_idle", backend, "median"],
                "<=",
                LOAD_TARGET,
                f"detect beside {procs} busy processes / idle, {backend}, "
                f"{robot['threads'][backend]} thread(s)",
            )
            r["paired_median"] = robot["latency_paired_ratio"][backend]
            ratios[f"robot_load_{backend}"] = r
    return ratios


def compute_limits(results: dict) -> dict:
    if not results.get("robot"):
        return {}
    return {
        "cold_start_torch": limit(
            results,
            ["robot", "cold_start", "torch", "import_load_s", "median"],
            "<=",
            COLD_TARGET_S,
            "cold start: import vergnet.inference + from_checkpoint (torch), s",
        )
    }


# -----------------------------------------------------------------------------
# Printing


def table(title: str, headers: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = lambda cells: "  ".join(  # noqa: E731
        c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths))
    )
    out = [f"\n{title}", line(headers), line(["-" * w for w in widths])]
    return "\n".join(out + [line(r) for r in rows])


def fmt(stats: dict, digits: int = 2) -> str:
    return f"{stats['median']:.{digits}f} ({stats['iqr']:.{digits}f})"


def header(results: dict) -> list[str]:
    m, s = results["machine"], results["settings"]
    what = f"GPU figures: {m['gpu']}" if m["device"] == "cuda" else "CPU figures"
    lines = [
        "=" * 78,
        f"VERGNet benchmark  ({what}; all numbers from this one run)",
        f"device   {m['device']}" + (f"  {m['gpu']}  CUDA {m['cuda']}" if "gpu" in m else ""),
        f"cpu      {m['cpu']}  ({m['cores']} cores available, {m['logical_cpus']} logical)",
        f"threads  torch.set_num_threads({m['torch_threads']})",
        f"software torch {m['torch']}, python {m['python']}, {m['platform']}",
        f"date     {m['date']}  commit {m['git_commit']}  load avg {m['loadavg_start']}",
        f"settings width {s['width']:g}, sizes {s['sizes']}, repeats {s['repeats']} "
        f"(train {s['train_repeats']}), warm-up {s['warmup']}{', QUICK' if s['quick'] else ''}",
        "times: median (IQR) over interleaved repeats",
    ]
    if m.get("busy"):
        lines.append(f"WARNING  {m['busy']}")
    return [*lines, "=" * 78]


def model_tables(results: dict) -> list[str]:
    lines = []
    for size, rows in results.get("complexity", {}).items():
        lines.append(
            table(
                f"Complexity at {size} x {size} (per image; MACs = FLOPs / 2)",
                ["model", "parameters", "GMACs"],
                [[v, f"{r['parameters']:,}", f"{r['gmacs']:.3f}"] for v, r in rows.items()],
            )
        )
    for size, by_batch in results.get("inference", {}).items():
        batches = list(by_batch)
        rows = [[v] + [fmt(by_batch[b][v]) for b in batches] for v in by_batch[batches[0]]]
        lines.append(
            table(
                f"Inference latency, ms per image, {size} px, eval + inference_mode "
                "(vergnet = grasp path, vergnet+enh = with the enhancement head)",
                ["model"] + [f"batch {b}" for b in batches],
                rows,
            )
        )
    for scale, entry in results.get("train", {}).items():
        rows = [
            [v, fmt(r["ms_per_image"], 1), f"{r['images_per_s']:.2f}"]
            for v, r in entry["models"].items()
        ]
        if scale in results["decode_metric"]:  # timed in the same interleave
            d = results["decode_metric"][scale]["ms_per_image"]
            rows.append(["decode+metric", fmt(d, 3), f"{1000 / d['median']:.0f}"])
        lines.append(
            table(
                f"Training step ({scale}): {entry['size']} px, width {entry['width']:g}, "
                f"batch {entry['batch']}, GraspModule.training_step + backward + optimiser step",
                ["model", "ms/image", "images/s"],
                rows,
            )
        )
    return lines


def data_tables(results: dict) -> list[str]:
    if "data_loading" not in results:
        return []
    rows = []
    for size, by_workers in results["data_loading"].items():
        for w, r in by_workers.items():
            rows.append([f"{size} px", w, fmt(r["images_per_s"], 1)])
    lines = [
        table(
            "Data loading: synthetic train loader (augmentation, the default job's low light), CPU",
            ["input", "workers", "images/s"],
            rows,
        )
    ]
    st = results["data_profile"]
    rows = [["dataset[i] (train), plain timing", f"{st['getitem_ms']:.2f}"]]
    rows += [[f"  cProfile cumulative: {k}", f"{v:.2f}"] for k, v in st["functions_ms"].items()]
    rows += [[f"  uncached / full frame: {k}", f"{v:.2f}"] for k, v in st["files_ms"].items()]
    lines.append(
        table(
            f"Where a training sample's time goes ({st['frame'][0]}x{st['frame'][1]} frame -> "
            f"{st['size']} px, 1 thread, {st['samples']} samples)",
            ["stage", "ms/sample"],
            rows,
        )
    )
    return lines


def robot_tables(robot: dict) -> list[str]:
    c = robot["checkpoint"]
    rows = []
    for name, r in robot["cold_start"].items():
        rows.append(
            [name, fmt(r["import_load_s"]), fmt(r["import_s"]), fmt(r["load_s"]),
             fmt(r["first_detect_s"], 3), fmt(r["process_s"]), f"{r['first']:.2f}",
             "yes" if r["torch_imported"] else "no"]
        )  # fmt: skip
    lines = [
        table(
            f"Robot cold start, s (fresh interpreter; {c['model']}, {c['input_size']} px): "
            "import vergnet.inference + GraspDetector.from_checkpoint",
            [
                "backend",
                "import+load",
                "import",
                "load",
                "1st detect",
                "process",
                "first run",
                "torch",
            ],
            rows,
        )  # fmt: skip
    ]
    rows = []
    for name, idle in robot["latency_idle"].items():
        loaded = robot["latency_loaded"][name]
        cpu_idle, cpu_loaded = robot["cpu_ms_idle"][name], robot["cpu_ms_loaded"][name]
        rows.append(
            [name, str(robot["threads"][name]), fmt(idle), fmt(loaded),
             f"{loaded['median'] / idle['median']:.2f}x",
             f"{robot['latency_paired_ratio'][name]:.2f}x",
             f"{cpu_idle['median']:.1f} / {cpu_loaded['median']:.1f}"]
        )  # fmt: skip
    load = robot["load"]
    lines.append(
        table(
            f"Robot detect latency, ms per call ({robot['frame'][0]}x{robot['frame'][1]} frame, "
            f"top-1), idle and beside {load['busy_processes']} busy processes, alternating "
            f"(load avg before {(load['loadavg_before'] or ['?'])[0]:.1f})",
            ["backend", "threads", "idle", "loaded", "loaded/idle", "paired", "CPU ms idle/loaded"],
            rows,
        )
    )
    return lines


def report(results: dict) -> str:
    lines = header(results) + model_tables(results) + data_tables(results)
    if results.get("robot"):
        lines += robot_tables(results["robot"])
    lines.append("\n" + "=" * 78)
    for key, r in results["ratios"].items():
        if key.startswith("latency_"):
            lines.append(
                f">>> {r['label']}: {r['value']:.3f}x  (target <= {LATENCY_TARGET}x, same run; "
                f"paired per round {r['paired_median']:.3f}x)"
            )
    lines.append("=" * 78)
    targets = [*results["ratios"].values(), *results.get("limits", {}).values()]
    lines.append(
        table(
            "Targets",
            ["target", "measured", "wanted", "result"],
            [
                [r["label"], f"{r['value']:.3f}", r["target"], "PASS" if r["pass"] else "FAIL"]
                for r in targets
            ],
        )
    )
    return "\n".join(lines)
