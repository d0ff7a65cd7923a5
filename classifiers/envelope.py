"""The declared acquisition envelope: the DAQ chains a bank is trained to ignore (issue 14).

The envelope (a TOML file, :data:`DEFAULT_ENVELOPE` shipped in the package) bounds what an
acquisition chain may do to the ideal surface signals: sample rate, anti-alias filter (order, or
none, and cutoff), gain error, white noise, quantisation step (a 12-bit ADC over a range of 4096
steps, which also sets where a start-up transient clips) and offset.  :meth:`DAQEnvelope.record`
draws one chain across it and records a measurement table through :func:`classifiers.daq.acquire`;
training records copies of every run that way, and the frame features
(:mod:`classifiers.features`) put their noise floors at the envelope's upper end.
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from fmus.errors import InputError

from classifiers.daq import DAQSettings, acquire
from classifiers.measurements import CHANNELS

#: The envelope ``drilltwin train`` uses unless given ``--daq-envelope``.
DEFAULT_ENVELOPE = Path(__file__).with_name("daq_envelope.toml")

#: Resolution of the drawn chains' ADC; the quantisation step sets the range.
BITS = 12


@dataclass(frozen=True)
class ChannelEnvelope:
    """Bounds of one channel, channel units."""

    max_noise: float
    max_step: float
    min_step: float
    max_offset: float

    def __post_init__(self) -> None:
        for name in ("max_noise", "max_step", "min_step", "max_offset"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value!r}")
        if not 0 < self.min_step <= self.max_step:
            raise ValueError(f"steps must satisfy 0 < min_step <= max_step, got {self.min_step} and {self.max_step}")


@dataclass(frozen=True)
class DAQEnvelope:
    """The acquisition chains a bank must not tell apart.

    Parameters
    ----------
    min_rate_hz, max_rate_hz : float
        Sample rates, Hz.
    aa_orders : tuple of int
        Butterworth orders of the anti-alias filter (0: none).
    min_cutoff, max_cutoff : float
        Anti-alias cutoff as a fraction of the sample rate, in (0, 0.5).
    max_gain_error : float
        Largest relative gain error.
    channels : tuple of ChannelEnvelope
        One per channel, :data:`classifiers.measurements.CHANNELS` order.
    """

    min_rate_hz: float
    max_rate_hz: float
    aa_orders: tuple[int, ...]
    min_cutoff: float
    max_cutoff: float
    max_gain_error: float
    channels: tuple[ChannelEnvelope, ...]

    def __post_init__(self) -> None:
        if not 0 < self.min_rate_hz <= self.max_rate_hz:
            raise ValueError(f"sample rates must satisfy 0 < min_hz <= max_hz, got {self.min_rate_hz}, {self.max_rate_hz}")
        if not self.aa_orders or any(not isinstance(o, int) or o < 0 for o in self.aa_orders):
            raise ValueError(f"anti_alias orders must be non-negative integers, got {self.aa_orders!r}")
        if not 0 < self.min_cutoff <= self.max_cutoff < 0.5:
            raise ValueError(f"anti_alias cutoffs must satisfy 0 < min <= max < 0.5, got {self.min_cutoff}, {self.max_cutoff}")
        if not 0 <= self.max_gain_error < 0.5:
            raise ValueError(f"gain max_error must be in [0, 0.5), got {self.max_gain_error}")
        if len(self.channels) != len(CHANNELS):
            raise ValueError(f"the envelope needs the channels {CHANNELS}")

    @classmethod
    def from_toml(cls, path: Path) -> "DAQEnvelope":
        """Read an envelope file; a missing file, bad TOML or a bad value is one-line InputError."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such DAQ envelope file")
        try:
            doc = tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: not valid TOML ({exc})") from exc
        return cls.from_dict(doc, str(path))

    @classmethod
    def from_dict(cls, doc: dict, source: str = "envelope") -> "DAQEnvelope":
        """An envelope from the TOML layout (also what :meth:`to_dict` writes)."""
        try:
            rate, aa, channels = doc["sample_rate"], doc["anti_alias"], doc["channels"]
            unknown = sorted(set(channels) - set(CHANNELS))
            if unknown:
                raise InputError(f"{source}: unknown channel {unknown[0]!r}; channels are {', '.join(CHANNELS)}")
            return cls(
                min_rate_hz=float(rate["min_hz"]), max_rate_hz=float(rate["max_hz"]),
                aa_orders=tuple(aa["orders"]), min_cutoff=float(aa["min_cutoff"]), max_cutoff=float(aa["max_cutoff"]),
                max_gain_error=float(doc["gain"]["max_error"]),
                channels=tuple(ChannelEnvelope(**{k: float(v) for k, v in channels[c].items()}) for c in CHANNELS),
            )
        except KeyError as exc:
            raise InputError(f"{source}: missing entry {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise InputError(f"{source}: {exc}") from exc

    def to_dict(self) -> dict:
        """The TOML layout as a plain dict (kept in the model directory)."""
        return {
            "sample_rate": {"min_hz": self.min_rate_hz, "max_hz": self.max_rate_hz},
            "anti_alias": {"orders": list(self.aa_orders), "min_cutoff": self.min_cutoff, "max_cutoff": self.max_cutoff},
            "gain": {"max_error": self.max_gain_error},
            "channels": {c: asdict(e) for c, e in zip(CHANNELS, self.channels)},
        }

    def max_white_noise(self) -> np.ndarray:
        """Largest white-noise rms of each channel, sensor noise and quantisation together, shape (n_channels,)."""
        return np.array([np.hypot(e.max_noise, e.max_step / np.sqrt(12.0)) for e in self.channels])

    def draw(self, rng: np.random.Generator) -> tuple[DAQSettings, np.ndarray, np.ndarray]:
        """One chain: its DAQ settings (noise and step per channel), gains and offsets per channel."""
        # Sample rates log-uniform, on a 4 Hz grid so that a 0.25 s frame is a whole number of samples.
        rate = 4.0 * max(1, round(np.exp(rng.uniform(np.log(self.min_rate_hz), np.log(self.max_rate_hz))) / 4.0))
        steps = np.array([np.exp(rng.uniform(np.log(e.min_step), np.log(e.max_step))) for e in self.channels])
        offsets = np.array([rng.uniform(-e.max_offset, e.max_offset) for e in self.channels])
        ranges = tuple((float(o - 0.5 * q * 2**BITS), float(o + 0.5 * q * 2**BITS)) for o, q in zip(offsets, steps))
        settings = DAQSettings(
            sample_rate_hz=rate, anti_alias_order=int(rng.choice(self.aa_orders)),
            anti_alias_cutoff=float(rng.uniform(self.min_cutoff, self.max_cutoff)), bits=BITS, ranges=ranges,
            noise_std=tuple(float(rng.uniform(0.0, e.max_noise)) for e in self.channels), adc_noise_lsb=0.0,
            gain_error_std=0.0, offset_error_lsb=0.0,
        )
        gains = 1.0 + rng.uniform(-self.max_gain_error, self.max_gain_error, size=len(self.channels))
        return settings, gains, offsets

    def record(self, table: pd.DataFrame, rng: np.random.Generator) -> pd.DataFrame:
        """``table`` (ideal measurements) recorded through one chain drawn across the envelope.

        The ADC range of a channel is centred on its offset (a chain is set up so that the signal
        it expects sits mid-range), so an offset alone never clips; a narrow current range clips
        the start-up transient, as the envelope allows.
        """
        settings, gains, offsets = self.draw(rng)
        biased = table.copy()
        for j, channel in enumerate(CHANNELS):
            biased[channel] = gains[j] * table[channel].to_numpy(dtype=float) + offsets[j]
        return acquire(biased, settings, rng)


def load_envelope(path: Path | None = None) -> DAQEnvelope:
    """The envelope of ``path``, or the shipped :data:`DEFAULT_ENVELOPE`."""
    return DAQEnvelope.from_toml(DEFAULT_ENVELOPE if path is None else path)
