"""A small synthetic stand-in for simulator runs, for TESTS ONLY.

Each class is a simple physically-motivated signal process on the four surface channels, at lab
scale (string top near 100 rpm, 3-lobe cam):

* stick-slip: sawtooth oscillation of rotary speed and motor current at 0.5-1.5 Hz (slow wind-up,
  fast slip), with a small axial kick at each slip; amplitude by severity;
* bit bounce: axial impacts at lobes x rotation frequency, each a decaying 70 Hz platform ring;
* whirl: lateral acceleration magnitude with a ripple at the whirl frequency (backward whirl, fast,
  for H; forward, at the rotation frequency, for M and L), extra current from wall friction;
* normal: steady speed and current with a small once-per-turn ripple.

Plus Gaussian sensor noise on every channel.  Run-to-run variation: speed, frequencies and
amplitudes drawn per seed.  The product must not be tuned to this; its targets are measured on the
real simulator's data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from fmus.signals import MEASUREMENT_COLUMNS

from classifiers.labels import CLASSES
from tests.conftest import SEED  # the suite's one seed: every classifier test and the benchmark draw from it

SEVERITY = {"H": 1.0, "M": 0.5, "L": 0.22}
NOISE = (0.01, 0.05, 0.02, 0.05)  # A, m/s2, rad/s, m/s2 in MEASUREMENT_COLUMNS order after time


def _sawtooth(phase: np.ndarray, rise: float = 0.8) -> np.ndarray:
    """Slow linear rise over ``rise`` of the cycle, fast fall: in [-1, 1]."""
    p = np.mod(phase / (2 * np.pi), 1.0)
    return np.where(p < rise, 2 * p / rise - 1, 1 - 2 * (p - rise) / (1 - rise))


def _impacts(t: np.ndarray, rate_hz: float, amplitude: float, rng: np.random.Generator) -> np.ndarray:
    """Train of decaying 70 Hz rings at ``rate_hz``, each amplitude jittered by 20 %."""
    out = np.zeros_like(t)
    fs = 1 / (t[1] - t[0])
    ring_t = np.arange(int(0.08 * fs)) / fs
    ring = np.exp(-ring_t / 0.012) * np.sin(2 * np.pi * 70 * ring_t)
    for start in np.arange(rng.uniform(0, 1 / rate_hz), t[-1] - t[0], 1 / rate_hz):
        i = int(start * fs)
        n = min(len(ring), len(t) - i)
        out[i : i + n] += amplitude * rng.uniform(0.8, 1.2) * ring[:n]
    return out


def synthetic_run(label: str, seed: int, duration: float = 20.0, fs: float = 1000.0,
                  noise: tuple[float, ...] = NOISE) -> pd.DataFrame:
    """One run of class ``label``: a measurement table of ``duration`` s at ``fs`` Hz, with white
    sensor noise of ``noise`` (rms per channel; zeros: as ideal as the simulator's signals)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * fs))) / fs
    omega = 10.4 * rng.uniform(0.95, 1.05)
    f_rot = omega / (2 * np.pi)
    current = np.full_like(t, 1.0 * rng.uniform(0.95, 1.05))
    speed = np.full_like(t, omega)
    axial = np.zeros_like(t)
    lateral = np.full_like(t, 0.05)
    turn = np.sin(2 * np.pi * f_rot * t + rng.uniform(0, 2 * np.pi))
    current += 0.01 * turn
    speed += 0.02 * turn
    mechanism, _, level = label.partition("-")
    a = SEVERITY.get(level, 0.0) * rng.uniform(0.9, 1.1)
    if mechanism == "SS":
        f_ss = rng.uniform(0.5, 1.5)
        saw = _sawtooth(2 * np.pi * f_ss * t + rng.uniform(0, 2 * np.pi))
        speed += -2.0 * a + 3.0 * a * saw
        current += 0.2 * a + 0.6 * a * saw
        axial += _impacts(t, f_ss, 3.0 * a, rng)
    elif mechanism == "BB":
        axial += _impacts(t, 3 * f_rot, 30.0 * a, rng)
        current += 0.05 * a * np.sin(2 * np.pi * 3 * f_rot * t)
        speed += 0.2 * a * np.sin(2 * np.pi * 3 * f_rot * t)
    elif mechanism == "WH":
        f_w = 3 * f_rot * rng.uniform(0.9, 1.1) if level == "H" else f_rot
        lateral += 4.0 * a * (1 + 0.3 * np.sin(2 * np.pi * f_w * t))
        current += 0.1 * a + 0.03 * a * np.sin(2 * np.pi * f_w * t)
        axial += 0.5 * a * np.sin(2 * np.pi * 2 * f_w * t)
    channels = [current, axial, speed, lateral]
    for x, sigma in zip(channels, noise):
        x += rng.normal(0.0, sigma, size=t.size)
    lateral_magnitude = np.abs(channels[3])
    return pd.DataFrame(dict(zip(MEASUREMENT_COLUMNS, [t, channels[0], channels[1], channels[2], lateral_magnitude])))


def write_dataset(directory: Path, seed: int, runs_per_class: int = 4, duration: float = 20.0,
                  labels: tuple[str, ...] = CLASSES, fmt: str = "parquet") -> Path:
    """Write a training-set directory in the manifest format of the data contract.

    Besides one ok run per (class, index), the manifest holds a failed run (no file) that must be
    skipped, extra parameter and truth columns that must be ignored, and ``label_ok`` False on the
    first run of the first class.  The synthetic runs start in their condition (no start-up
    transient), so every run's ``settle`` is 0.
    """
    directory = Path(directory)
    (directory / "runs").mkdir(parents=True, exist_ok=True)
    rows = []
    for c, label in enumerate(labels):
        for k in range(runs_per_class):
            run_seed = seed * 1000 + c * 100 + k
            name = f"runs/{label}_{k:04d}.{fmt}"
            table = synthetic_run(label, run_seed, duration)
            if fmt == "parquet":
                table.to_parquet(directory / name, index=False)
            else:
                table.to_csv(directory / name, index=False)
            rows.append({"run_id": f"{label}_{k:04d}", "scenario": label, "seed": run_seed, "status": "ok",
                         "label": label, "label_ok": not (c == 0 and k == 0), "file": name, "settle": 0.0,
                         "drillstring.wob": 20.0, "truth.stick_slip_index": 0.1, "error": ""})
    rows.append({"run_id": "broken", "scenario": labels[0], "seed": -1, "status": "failed", "label": "",
                 "label_ok": False, "file": "runs/missing.parquet", "settle": 0.0, "drillstring.wob": 20.0,
                 "truth.stick_slip_index": float("nan"), "error": "SimulationError: diverged"})
    pd.DataFrame(rows).to_csv(directory / "manifest.csv", index=False)
    return directory
