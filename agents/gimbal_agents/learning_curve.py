"""What the learning-curve plots of the RL trainers (``sb3_train``, ``rllib_train``) share: the
axes' finish, the note that replaces empty axes, and the atomic write."""

from __future__ import annotations

from typing import Any

from gimbal_gym import atomic


def finish(fig: Any, ax: Any, png: str, title: str, xlabel: str, empty: str | None) -> None:
    """Label ``ax`` (episode return against ``xlabel``), put ``empty`` in the middle of the axes
    when no episode finished (None: there are points), and write ``fig`` to ``png`` atomically."""
    if empty is not None:
        ax.text(0.5, 0.5, empty, transform=ax.transAxes, ha="center", va="center", fontsize=12)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("episode return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic.save_figure(fig, png)
