"""Issue 14, three channels: how far any surface feature separates NORMAL, WH-L and WH-M.

    python tests/benchmarks/bench_three_channel_separation.py --model MODEL --train TRAIN --eval EVAL [EVAL2 ...]

Without the lateral accelerometer the bank confuses normal drilling with light and medium forward
whirl.  The forward whirl's wall contact shows at the surface only as a ripple of the drive at 1-3
times the spin frequency, so this asks whether a window-level, spin-synchronous narrowband line
(20 s: 0.05 Hz bins, where a 0.25 s frame's 4 Hz bins hold about 80 times the noise power) stands
above the measured noise floor, clean and through the acquisition chains of the bank's envelope.

Per 20 s window (the first after each run's start-up), for the motor current, the rotary speed and
the axial acceleration, all band-limited onto the features' 500 Hz grid
(:func:`classifiers.features.band_limited`), at ``k = 1, 2, 3`` times the spin frequency (the
window's mean speed over 2 pi):

* ``a_k``: the Hann-windowed amplitude of the line (channel units);
* ``e_k = sqrt(max(a_k^2 - N_k, 0))``: the line above its noise floor ``N_k``, the median squared
  amplitude at the frequencies 0.15-0.6 Hz either side of the line (outside the Hann main lobe).

Printed: each feature's class-conditional median and the AUC of NORMAL vs WH-L, WH-L vs WH-M and
NORMAL vs WH-M (the probability that a run of the more severe class gives the larger value; 0.5 is
no separation, 0 or 1 full separation), on the windows as simulated and through ``--chains`` chains
per run drawn across the model's envelope (the evaluation runs through the acceptance benchmark's
own chains, ``bench_daq_envelope.CHAIN_SEED``).  Beside them, the same for the bank's own
three-channel evidence: the log-likelihood ratio per frame between the classes' HMMs.  Last, the
best simple use of all of them: a Gaussian (linear discriminant) window-level classifier of the
three classes fitted on the ``TRAIN`` runs through chains and scored on the ``EVAL`` runs through
chains, against the bank's three-channel answer restricted to these classes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from sklearn.discriminant_analysis import LinearDiscriminantAnalysis
from sklearn.metrics import roc_auc_score
from sklearn.model_selection import GroupKFold, cross_val_score

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(Path(__file__).resolve().parent)]

from bench_daq_envelope import CHAIN_SEED  # noqa: E402
from classifiers.daq import DAQSettings, acquire  # noqa: E402
from classifiers.evaluation import run_spread  # noqa: E402
from classifiers.features import CANONICAL_RATE_HZ, band_limited  # noqa: E402
from classifiers.hmm_bank import HMMBank  # noqa: E402
from classifiers.measurements import CHANNELS, check_measurements, drop_settle, read_manifest, read_measurements, sample_rate  # noqa: E402

#: The classes the three channels confuse, least to most severe.
CLASSES = ("NORMAL", "WH-L", "WH-M")
PAIRS = (("NORMAL", "WH-L"), ("WH-L", "WH-M"), ("NORMAL", "WH-M"))
#: The paper's surface channels.
SURFACE = ("motor_current", "rotary_speed", "axial_acceleration")
HARMONICS = (1, 2, 3)
#: Noise-floor band either side of a line, Hz: outside a 20 s Hann window's main lobe (+-0.1 Hz).
FLOOR_BAND_HZ = (0.15, 0.6)
#: Seed of the training runs' chains (the evaluation runs use the acceptance benchmark's).
TRAIN_CHAIN_SEED = 1415
#: Noise of the sweep: shares of the envelope's largest white noise, on every channel at once.
NOISE_SHARES = (0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


def spin_lines(table: pd.DataFrame, window_s: float) -> dict[str, float]:
    """``a_k`` and ``e_k`` (module docstring) of the first ``window_s`` of a checked table."""
    fs = sample_rate(table)
    n = int(round(window_s * CANONICAL_RATE_HZ))
    signals = {c: band_limited(table[c].to_numpy(dtype=float), fs)[:n] for c in SURFACE}
    spin = abs(float(signals["rotary_speed"].mean()))
    t = np.arange(n) / CANONICAL_RATE_HZ
    window = np.hanning(n)
    gain = 2.0 / window.sum()
    out = {}
    for channel, x in signals.items():
        dev = window * (x - x.mean())
        for k in HARMONICS:
            line = k * spin / (2 * np.pi)
            side = np.concatenate([np.linspace(-FLOOR_BAND_HZ[1], -FLOOR_BAND_HZ[0], 10),
                                   np.linspace(FLOOR_BAND_HZ[0], FLOOR_BAND_HZ[1], 10)])
            freqs = np.concatenate([[line], line + side])
            amplitude = gain * np.abs(np.exp(-2j * np.pi * np.outer(freqs, t)) @ dev)
            floor = float(np.median(amplitude[1:] ** 2))
            out[f"{channel} a{k}"] = float(amplitude[0])
            out[f"{channel} e{k}"] = float(np.sqrt(max(amplitude[0] ** 2 - floor, 0.0)))
    return out


def _likelihood_ratios(bank: HMMBank, table: pd.DataFrame) -> dict[str, float]:
    """The bank's three-channel log-likelihood ratios per frame of the first window, nats."""
    result = bank.classify_frame(table.assign(lateral_acceleration=np.nan), hop_s=bank.window_s)
    ll = dict(zip(bank.classes_, result.avg_ll[0]))
    out = {f"HMM ll {b} - {a}": ll[b] - ll[a] for a, b in PAIRS}
    out.update({f"ll {c}": ll[c] for c in CLASSES})
    return out


def _windows(bank: HMMBank, dirs: list[Path], chains: int, seed: int, hmm: bool = True,
             record=None) -> pd.DataFrame:
    """One row per window: label, run, chain (-1: as simulated) and the features; ``record(table,
    rng)`` is the chain (default: one drawn across the bank's envelope)."""
    record = bank.envelope_.record if record is None else record
    runs = pd.concat([read_manifest(d) for d in dirs], ignore_index=True)
    rows = []
    for i, r in enumerate(runs.itertuples()):
        if r.label not in CLASSES:
            continue
        ideal = read_measurements(r.path)
        # Numbered as the acceptance benchmark numbers them: its chain [seed, i, k] for the same run.
        for k in range(-1 if hmm else 0, chains):
            table = ideal if k < 0 else check_measurements(record(ideal, np.random.default_rng([seed, i, k])))
            window = drop_settle(table, r.settle)
            window = window[window["time"] < window["time"].iloc[0] + bank.window_s]
            rows.append({"label": r.label, "run": i, "chain": k, **spin_lines(window, bank.window_s),
                         **(_likelihood_ratios(bank, window) if hmm else {})})
    return pd.DataFrame(rows)


def _sweep_chain(bank: HMMBank, share: float):
    """The envelope's slowest chain (500 Hz, 4th-order anti-alias at 0.4 of the rate, 24 bits, no
    gain or offset) with white noise of ``share`` of the envelope's largest on every channel."""
    settings = DAQSettings(sample_rate_hz=bank.envelope_.min_rate_hz, anti_alias_order=4, anti_alias_cutoff=0.4, bits=24,
                           ranges=((-20.0, 20.0), (-500.0, 500.0), (-100.0, 100.0), (-500.0, 500.0)),
                           noise_std=tuple(float(v) for v in share * bank.envelope_.max_white_noise()),
                           adc_noise_lsb=0.0, gain_error_std=0.0, offset_error_lsb=0.0)
    return lambda table, rng: acquire(table, settings, rng)


def _auc(frame: pd.DataFrame, feature: str, low: str, high: str) -> float:
    pick = frame[frame["label"].isin((low, high))]
    return float(roc_auc_score(pick["label"] == high, pick[feature]))


def _table(title: str, frame: pd.DataFrame, features: list[str]) -> None:
    print(f"{title} ({', '.join(f'{c} {int(np.sum(frame.label == c))}' for c in CLASSES)} windows)")
    print(f"  {'feature':<30}" + "".join(f"{'median ' + c:>15}" for c in CLASSES)
          + "".join(f"{'AUC ' + a + '<' + b:>20}" for a, b in PAIRS))
    for feature in features:
        medians = [float(frame.loc[frame.label == c, feature].median()) for c in CLASSES]
        print(f"  {feature:<30}" + "".join(f"{m:>15.3g}" for m in medians)
              + "".join(f"{_auc(frame, feature, a, b):>20.3f}" for a, b in PAIRS), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True, help="a trained bank (its envelope draws the chains)")
    parser.add_argument("--train", type=Path, nargs="+", required=True, help="sets the discriminant is fitted on")
    parser.add_argument("--eval", type=Path, nargs="+", required=True, help="held-out sets, as the acceptance benchmark's --eval")
    parser.add_argument("--chains", type=int, default=3, help="chains per run (default 3)")
    parser.add_argument("--out", type=Path, help="CSV of every window's features")
    args = parser.parse_args()
    bank = HMMBank.load(args.model)
    train = _windows(bank, args.train, args.chains, TRAIN_CHAIN_SEED)
    held = _windows(bank, args.eval, args.chains, CHAIN_SEED)
    if args.out:
        pd.concat([train.assign(set="train"), held.assign(set="eval")]).to_csv(args.out, index=False)
    features = [c for c in train.columns if c[:1] != "l" and c not in ("run", "chain")]
    for name, frame in (("training runs", train), ("held-out runs", held)):
        _table(f"{name}, as simulated (no acquisition chain)", frame[frame.chain < 0], features)
        _table(f"{name}, through {args.chains} chains each across the envelope", frame[frame.chain >= 0], features)

    lines = [c for c in features if c.startswith(SURFACE)]
    speed_lines = [c for c in lines if c.startswith("rotary_speed")]
    likelihoods = [f"ll {c}" for c in CLASSES]

    def inputs(frame: pd.DataFrame, logged: list[str], linear: list[str]) -> np.ndarray:
        # Line amplitudes span decades: their logarithms are what a Gaussian term would model.
        return np.column_stack([np.log10(frame[logged].clip(lower=1e-9).to_numpy()), frame[linear].to_numpy()])

    print("three-class window-level classifier (NORMAL, WH-L, WH-M) fitted on the training runs, its accuracy on "
          "the held-out with the run bootstrap 5-95 %:")
    variants = (("HMM log-likelihoods", [], likelihoods), ("speed lines", speed_lines, []), ("all lines", lines, []),
                ("speed lines + HMM log-likelihoods", speed_lines, likelihoods), ("all lines + HMM log-likelihoods", lines, likelihoods))
    for name, chained in (("as simulated", False), ("through chains", True)):
        fit, test = train[(train.chain >= 0) == chained], held[(held.chain >= 0) == chained]
        truth, runs = test.label.to_numpy(), test.run.to_numpy()
        answers = {"the bank's HMMs (largest likelihood)": np.array(CLASSES)[test[likelihoods].to_numpy().argmax(axis=1)]}
        for label, logged, linear in variants:
            lda = LinearDiscriminantAnalysis().fit(inputs(fit, logged, linear), fit.label)
            answers[f"discriminant of {label}"] = lda.predict(inputs(test, logged, linear))
        print(f"  {name} ({len(test)} windows):")
        for label, answer in answers.items():
            right = answer == truth
            spread = run_spread(lambda pick: np.mean(right[pick]), runs, seed=CHAIN_SEED)
            print(f"    {label:<58} {right.mean():.3f} ({spread['p5']:.3f}-{spread['p95']:.3f})", flush=True)

    print("noise sweep on the training runs, the envelope's slowest chain (500 Hz; the line's noise floor scales as "
          "noise / sqrt(rate), so 10 kHz at share s is 500 Hz at s / 4.5): AUC of the speed lines above their floor, "
          "and the three-class accuracy of the spin lines (linear discriminant, 5-fold by run)")
    speed = [f"rotary_speed e{k}" for k in HARMONICS]
    print(f"  {'share of max noise':<20}{'speed noise rad/s':>18}" + "".join(f"{f + ' ' + a + '<' + b:>30}" for f in speed for a, b in PAIRS[:2])
          + f"{'3-class accuracy':>18}")
    for share in NOISE_SHARES:
        frame = _windows(bank, args.train, 1, TRAIN_CHAIN_SEED + 1, hmm=False, record=_sweep_chain(bank, share))
        accuracy = cross_val_score(LinearDiscriminantAnalysis(), np.log10(frame[lines].clip(lower=1e-9).to_numpy()),
                                   frame.label, groups=frame.run, cv=GroupKFold(5)).mean()
        sigma = share * bank.envelope_.max_white_noise()[CHANNELS.index("rotary_speed")]
        print(f"  {share:<20g}{sigma:>18.3g}" + "".join(f"{_auc(frame, f, a, b):>30.3f}" for f in speed for a, b in PAIRS[:2])
              + f"{accuracy:>18.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
