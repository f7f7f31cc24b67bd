"""The web view's learning curve: an inline SVG drawn from the finished episodes (no plotting
library, no front-end build step)."""

from __future__ import annotations

from collections.abc import Sequence
from html import escape

__all__ = ["curve_svg"]

WIDTH, HEIGHT = 520, 220
LEFT, RIGHT, TOP, BOTTOM = 56, 16, 18, 34


def curve_svg(episodes: Sequence[tuple[int, int]], reward_per_step: float | None = None) -> str:
    """An SVG of the steps of each finished episode (``(episode, steps)`` pairs, in order), a
    line with a dot per episode; with ``reward_per_step`` (a constant reward per step) the
    title also gives the last episode's reward. With no finished episode it says so."""
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" '
             f'viewBox="0 0 {WIDTH} {HEIGHT}" role="img" aria-label="learning curve">',
             f'<rect width="{WIDTH}" height="{HEIGHT}" fill="#fff"/>']
    if not episodes:
        parts.append(f'<text x="{WIDTH / 2}" y="{HEIGHT / 2}" text-anchor="middle" '
                     'font-size="13" fill="#666">no episode has finished yet</text></svg>')
        return "".join(parts)
    xs = [int(e) for e, _ in episodes]
    ys = [int(n) for _, n in episodes]
    x0, x1 = min(xs), max(xs)
    top = max(ys)
    top = max(1, _nice(top))
    span_x = max(1, x1 - x0)
    plot_w, plot_h = WIDTH - LEFT - RIGHT, HEIGHT - TOP - BOTTOM

    def px(x: int) -> float:
        return LEFT + (x - x0) / span_x * plot_w if x1 > x0 else LEFT + plot_w / 2

    def py(y: float) -> float:
        return TOP + plot_h - y / top * plot_h

    # axes, ticks and labels
    parts.append(f'<line x1="{LEFT}" y1="{TOP + plot_h}" x2="{LEFT + plot_w}" '
                 f'y2="{TOP + plot_h}" stroke="#333"/>')
    parts.append(f'<line x1="{LEFT}" y1="{TOP}" x2="{LEFT}" y2="{TOP + plot_h}" stroke="#333"/>')
    for k in range(5):
        value = top * k / 4
        y = py(value)
        parts.append(f'<line x1="{LEFT - 4}" y1="{y:.1f}" x2="{LEFT + plot_w}" y2="{y:.1f}" '
                     'stroke="#ddd"/>')
        parts.append(f'<text x="{LEFT - 7}" y="{y + 4:.1f}" text-anchor="end" '
                     f'font-size="11">{value:g}</text>')
    for x in sorted({x0, x1}):
        parts.append(f'<text x="{px(x):.1f}" y="{TOP + plot_h + 15}" text-anchor="middle" '
                     f'font-size="11">{x}</text>')
    parts.append(f'<text x="{LEFT + plot_w / 2}" y="{HEIGHT - 4}" text-anchor="middle" '
                 'font-size="11">episode</text>')
    parts.append(f'<text x="12" y="{TOP + plot_h / 2}" text-anchor="middle" font-size="11" '
                 f'transform="rotate(-90 12 {TOP + plot_h / 2})">steps</text>')
    points = " ".join(f"{px(x):.1f},{py(y):.1f}" for x, y in zip(xs, ys))
    parts.append(f'<polyline points="{points}" fill="none" stroke="#1f77b4" stroke-width="2"/>')
    for x, y in zip(xs, ys):
        tip = f"episode {x}: {y} steps"
        if reward_per_step is not None:
            tip += f", reward {y * reward_per_step:g}"
        parts.append(f'<circle cx="{px(x):.1f}" cy="{py(y):.1f}" r="3" fill="#1f77b4">'
                     f'<title>{escape(tip)}</title></circle>')
    last = f"last: episode {xs[-1]}, {ys[-1]} steps"
    if reward_per_step is not None:
        last += f", reward {ys[-1] * reward_per_step:g}"
    parts.append(f'<text x="{LEFT + plot_w}" y="{TOP - 5}" text-anchor="end" '
                 f'font-size="11" fill="#333">{escape(last)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def _nice(value: float) -> float:
    """The smallest of 1, 2, 2.5, 5 times a power of ten that is at least ``value``."""
    if value <= 0:
        return 1
    power = 1
    while power * 10 <= value:
        power *= 10
    for step in (1, 2, 2.5, 5, 10):
        if step * power >= value:
            return step * power
    return 10 * power
