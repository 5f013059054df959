#!/usr/bin/env python3
"""Derive crona's compact 16 kHz HRIR table from the MIT KEMAR SOFA file.

Reads  shared/data/MIT_KEMAR_normal_pinna.sofa  (SOFA SimpleFreeFieldHRIR, 44.1 kHz, 710 directions,
azimuth counter-clockwise with 90 deg = left, receiver 0 = left ear at +y) and writes
server/acoustics/data/kemar_hrir_16k.bin, which crona-acoustics embeds.

Table layout (all little-endian):
  magic      8 bytes  b"CRHRIR01"
  u32        sample rate (16000)
  u32        number of elevations E
  u32        number of azimuths A (azimuth k is k * 360 / A degrees, counter-clockwise, 90 = left)
  u32        number of taps N
  f32 * E    elevations in degrees (ascending)
  f32 * (E * A * 2 * N)  HRIRs, indexed [elevation][azimuth][ear: 0 = left, 1 = right][tap]

Each table direction takes the measured direction nearest on the sphere (KEMAR's azimuth grid is
coarser than 5 deg away from the horizontal plane). HRIRs are resampled 44.1 kHz -> 16 kHz with a
polyphase FIR (scipy.signal.resample_poly, linear phase: both ears keep their relative delay),
diffuse-field equalised, truncated to N taps with a short raised-cosine fade-out, and scaled so that
the mean over all table directions of the per-ear energy is 1 (a unit-energy impulse arriving from a
random direction keeps unit energy at the ears on average).

Diffuse-field equalisation: the raw MIT measurements carry the loudspeaker's and the ear canal's
response (weak bass, a strong 2-3 kHz resonance), which would colour every rendered sound. The power
spectrum averaged over all 710 directions and both ears is smoothed to 1/3 octave, inverted (the boost
capped at +20 dB), made minimum-phase (real cepstrum) and applied to every HRIR alike, so interaural
and directional cues are untouched and only the common colouration goes.

Usage: python3 scripts/derive_hrir.py [--sofa PATH] [--out PATH]
Needs numpy, scipy and h5py (the SOFA file is netCDF-4 / HDF5), e.g. in a throwaway venv.
"""

import argparse
import pathlib
import struct

import h5py
import numpy as np
from scipy.signal import resample_poly

ROOT = pathlib.Path(__file__).resolve().parent.parent
ELEVATIONS_DEG = [-30.0, 0.0, 30.0, 60.0, 90.0]
AZIMUTH_STEP_DEG = 5
TAPS = 128
FADE_TAPS = 16
RATE_OUT = 16000
EQ_FFT = 1024
EQ_MAX_BOOST_DB = 20.0


def unit_vectors(az_deg, el_deg):
    az = np.radians(az_deg)
    el = np.radians(el_deg)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


def diffuse_field_equaliser(hrirs):
    """Minimum-phase spectrum (EQ_FFT // 2 + 1 bins) inverting the smoothed diffuse-field average."""
    power = np.mean(np.abs(np.fft.rfft(hrirs, EQ_FFT, axis=-1)) ** 2, axis=(0, 1))
    freqs = np.fft.rfftfreq(EQ_FFT, 1.0 / RATE_OUT)
    smoothed = np.empty_like(power)
    for k, f in enumerate(freqs):
        lo, hi = f * 2 ** (-1 / 6), f * 2 ** (1 / 6)
        band = (freqs >= lo) & (freqs <= hi) if f > 0 else freqs <= freqs[1]
        smoothed[k] = power[band].mean()
    gain = 1.0 / np.sqrt(smoothed)
    gain = np.minimum(gain, gain.min() * 10 ** (EQ_MAX_BOOST_DB / 20))
    cepstrum = np.fft.irfft(np.log(gain), EQ_FFT)
    fold = np.zeros(EQ_FFT)
    fold[0] = cepstrum[0]
    fold[1 : EQ_FFT // 2] = 2 * cepstrum[1 : EQ_FFT // 2]
    fold[EQ_FFT // 2] = cepstrum[EQ_FFT // 2]
    return np.exp(np.fft.rfft(fold))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sofa", type=pathlib.Path, default=ROOT.parent / "shared" / "data" / "MIT_KEMAR_normal_pinna.sofa"
    )
    parser.add_argument(
        "--out", type=pathlib.Path, default=ROOT / "server" / "acoustics" / "data" / "kemar_hrir_16k.bin"
    )
    args = parser.parse_args()

    with h5py.File(args.sofa, "r") as sofa:
        if sofa.attrs["SOFAConventions"] != b"SimpleFreeFieldHRIR":
            raise SystemExit("expected a SimpleFreeFieldHRIR SOFA file")
        rate_in = int(sofa["Data.SamplingRate"][0])
        source = sofa["SourcePosition"][:]  # (M, 3): azimuth deg, elevation deg, distance m
        irs = sofa["Data.IR"][:].astype(np.float64)  # (M, 2, N)
        receivers = sofa["ReceiverPosition"][:]
    # Receiver 0 must be the left ear (+y in the SOFA listener frame).
    if not receivers[0, 1, 0] > 0.0 > receivers[1, 1, 0]:
        raise SystemExit("unexpected receiver order: receiver 0 is not the left ear")

    resampled_all = resample_poly(irs, RATE_OUT, rate_in, axis=-1)
    equaliser = diffuse_field_equaliser(resampled_all)
    measured = unit_vectors(source[:, 0], source[:, 1])
    azimuths = np.arange(0, 360, AZIMUTH_STEP_DEG, dtype=np.float64)
    table = np.zeros((len(ELEVATIONS_DEG), len(azimuths), 2, TAPS))
    fade = 0.5 + 0.5 * np.cos(np.linspace(0.0, np.pi, FADE_TAPS))
    for e, elevation in enumerate(ELEVATIONS_DEG):
        for a, azimuth in enumerate(azimuths):
            target = unit_vectors(azimuth, elevation)
            nearest = int(np.argmax(measured @ target))
            equalised = np.fft.irfft(np.fft.rfft(resampled_all[nearest], EQ_FFT, axis=-1) * equaliser, EQ_FFT, axis=-1)
            hrir = equalised[:, :TAPS].copy()
            hrir[:, TAPS - FADE_TAPS :] *= fade
            table[e, a] = hrir
    table /= np.sqrt(np.mean(np.sum(table**2, axis=-1)))

    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "wb") as out:
        out.write(b"CRHRIR01")
        out.write(struct.pack("<4I", RATE_OUT, len(ELEVATIONS_DEG), len(azimuths), TAPS))
        out.write(np.asarray(ELEVATIONS_DEG, dtype="<f4").tobytes())
        out.write(table.astype("<f4").tobytes())
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
