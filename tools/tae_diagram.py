"""Draw TAE's architecture with the tensor shapes of a real forward pass.

Builds the registered ``tae`` enhancer with the options of ``conf/enhancer/tae.yaml`` (the
default TAE), runs one crop through ``TAE.outputs`` with forward hooks on its modules, and draws
the data flow (I → F → O → M → γ and the three curves; I → GPP → w; the fusion) with the shapes
and parameter counts recorded, as an SVG whose text stays text. It also writes the shapes as
JSON; ``tests/test_tae_diagram.py`` recomputes them and fails when the code and the figure part.

    PYTHONPATH=src python tools/tae_diagram.py [--size 256] [--out docs/assets/tae_architecture.svg]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
SVG = ROOT / "docs" / "assets" / "tae_architecture.svg"
SHAPES = ROOT / "docs" / "assets" / "tae_architecture.json"


def default_options() -> dict[str, Any]:
    """The model options of ``conf/enhancer/tae.yaml``, the one source of TAE's defaults."""
    config = yaml.safe_load((ROOT / "conf" / "enhancer" / "tae.yaml").read_text(encoding="utf-8"))
    return {k: v for k, v in config.items() if k not in ("_target_", "name", "weights")}


def measure(size: int = 256) -> dict[str, Any]:
    """Shapes (batch 1, ``size``² crop) and parameter counts of the default TAE's parts."""
    import torch

    from tae.enhancers import load_enhancer

    model = load_enhancer("tae", **default_options())
    shapes: dict[str, list[int]] = {}

    def keep(name: str, inputs: bool = False):
        def hook(_module, args, output):
            shapes[name] = list((args[0] if inputs else output).shape)
        return hook

    hooks = [
        model.features.register_forward_hook(keep("F")),
        model.objectness.register_forward_hook(keep("objectness_input", inputs=True)),
        model.objectness.context.register_forward_hook(keep("objectness_context")),
        model.mask.register_forward_hook(keep("mask_input", inputs=True)),
        model.mask.layers[0].register_forward_hook(keep("mask_hidden")),
        model.mask.register_forward_hook(keep("mask_cnn")),
        model.gpp.features.register_forward_hook(keep("gpp_input", inputs=True)),
    ]
    x = torch.rand(1, 3, size, size, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        out = model.outputs(x)
    for hook in hooks:
        hook.remove()
    shapes.update({
        "I": list(x.shape),
        "O": list(out["objectness"].shape),
        "M": list(out["mask"].shape),
        "gamma": list(out["gamma"].shape),
        "alpha": list(out["alpha"].shape),
        "curve": list(out["gamma"].shape),
        "w": list(out["weights"].shape),
        "Y": list(out["enhanced"].shape),
    })
    params = {name: sum(p.numel() for p in getattr(model, name).parameters())
              for name in ("features", "objectness", "mask", "gpp", "alpha")}
    params["total"] = sum(p.numel() for p in model.parameters())
    return {"size": size, "shapes": shapes, "params": params}


def shape_text(shape: list[int]) -> str:
    return "(" + ", ".join(str(s) for s in shape) + ")"


def draw(measured: dict[str, Any], path: Path) -> None:
    """The figure: one box per module, one labelled arrow per tensor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    plt.rcParams.update({"svg.fonttype": "none", "svg.hashsalt": "tae", "font.size": 8.5,
                         "font.family": "DejaVu Sans"})
    s, p = measured["shapes"], measured["params"]
    fig, ax = plt.subplots(figsize=(13.5, 6.6))
    ax.set_xlim(0, 26.6)
    ax.set_ylim(-0.6, 10.8)
    ax.axis("off")
    mono = {"family": "DejaVu Sans Mono", "fontsize": 7.5, "color": "#1a237e"}

    def box(x, y, w, h, title, lines, colour):
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.05,rounding_size=0.15",
                                    facecolor=colour, edgecolor="#37474f", linewidth=1.0))
        ax.text(x + w / 2, y + h - 0.3, title, ha="center", va="top", fontweight="bold")
        for k, line in enumerate(lines):
            ax.text(x + w / 2, y + h - 0.8 - 0.5 * k, line, ha="center", va="top", fontsize=7, color="#263238")

    def arrow(points, label="", at=None, **where):
        for (x0, y0), (x1, y1) in zip(points[:-2], points[1:-1]):
            ax.plot([x0, x1], [y0, y1], color="#455a64", lw=1.0)
        ax.annotate("", xy=points[-1], xytext=points[-2],
                    arrowprops={"arrowstyle": "-|>", "color": "#455a64", "lw": 1.0, "shrinkA": 0, "shrinkB": 0})
        if label:
            ax.text(*at, label, **{"ha": "center", "va": "bottom", **where, **mono})

    blue, green, orange, grey = "#e3f2fd", "#e8f5e9", "#fff3e0", "#eceff1"
    box(0.2, 4.4, 2.9, 2.2, "Input I", ["RGB crop in [0, 1]", shape_text(s["I"])], grey)
    box(4.2, 7.6, 4.6, 3.1, "F: HighlightNet trunk", ["e_conv1 … e_conv6, 3×3", "on the grey image",
                                                       "F = cat(x1, x6)", f"{p['features']:,} params"], blue)
    box(11.6, 7.6, 5.0, 3.1, "O: objectness head", ["reads cat(I, F) " + shape_text(s["objectness_input"]),
                                                     "3 dilated 3×3 at 1/4 " + shape_text(s["objectness_context"]),
                                                     "+ a full-resolution 1×1", f"{p['objectness']:,} params"], blue)
    box(19.4, 7.6, 5.0, 3.1, "M: mask f_CNN", ["reads cat(O, F) " + shape_text(s["mask_input"]),
                                                "1st 3×3 at stride 2 " + shape_text(s["mask_hidden"]),
                                                "M = O ⊙ f_CNN(cat(O, F))", f"{p['mask']:,} params"], blue)
    box(19.4, 3.5, 5.0, 3.2, "Curves C_k(I)", ["γ = α^M, α " + shape_text(s["alpha"]) + " in [0.2, 0.3]",
                                              "C1 = (I + 10⁻³)^γ", "C2 = log(1 + 10 I) / log 11",
                                              "C3 = 1 / (1 + e^(−10 (I − 0.5)))",
                                              "each " + shape_text(s["curve"])], orange)
    box(8.0, 0.0, 4.8, 2.9, "GPP", ["area pool to " + shape_text(s["gpp_input"]),
                                    "3 stride-2 3×3 convs, mean, linear",
                                    "softmax over the curves, ≤ 0.9", f"{p['gpp']:,} params"], green)
    box(19.4, 0.0, 5.0, 2.6, "Fusion", ["Y = I + M ⊙ (Σ_k w_k C_k − I)", "output Y " + shape_text(s["Y"])], orange)
    arrow([(1.65, 6.6), (4.2, 9.15)], "grey", at=(2.5, 8.0))
    arrow([(8.8, 9.15), (11.6, 9.15)], "F\n" + shape_text(s["F"]), at=(10.2, 8.35))
    arrow([(3.1, 6.4), (11.6, 7.95)], "I", at=(7.4, 7.3))
    arrow([(16.6, 9.15), (19.4, 9.15)], "O\n" + shape_text(s["O"]), at=(18.0, 8.35))
    arrow([(21.9, 7.6), (21.9, 6.7)], "M " + shape_text(s["M"]), at=(22.1, 6.95), ha="left")
    arrow([(3.1, 5.2), (19.4, 5.2)], "I", at=(11.2, 5.3))
    arrow([(1.65, 4.4), (8.0, 1.45)], "I", at=(4.3, 2.6))
    arrow([(12.8, 1.45), (19.4, 1.45)], "w " + shape_text(s["w"]), at=(16.1, 1.55))
    arrow([(21.9, 3.5), (21.9, 2.6)], "C_k", at=(22.1, 2.85), ha="left")
    arrow([(24.4, 9.15), (25.5, 9.15), (25.5, 1.3), (24.4, 1.3)], "M", at=(25.75, 5.3), ha="left")
    ax.text(13.3, -0.5, f"default TAE (conf/enhancer/tae.yaml), one {measured['size']}² crop, batch 1: "
            f"{p['total']:,} parameters; shapes from hooks on a forward pass (tools/tae_diagram.py)",
            ha="center", va="bottom", fontsize=7.5, color="#546e7a")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="svg", bbox_inches="tight", metadata={"Date": None, "Creator": None})
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256, help="side of the square crop (default 256, the paper's)")
    parser.add_argument("--out", type=Path, default=SVG, help="the SVG to write (the JSON goes beside it)")
    args = parser.parse_args()
    measured = measure(args.size)
    draw(measured, args.out)
    args.out.with_suffix(".json").write_text(json.dumps(measured, indent=1) + "\n", encoding="utf-8")
    print(f"{args.out} and {args.out.with_suffix('.json')}: {measured['params']['total']:,} parameters")


if __name__ == "__main__":
    main()
