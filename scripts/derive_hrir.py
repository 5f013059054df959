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
truncated to N taps with a short raised-cosine fade-out, and scaled so that the mean over all table
directions of the per-ear energy is 1 (a unit-energy impulse arriving from a random direction keeps
unit energy at the ears on average).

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


def unit_vectors(az_deg, el_deg):
    az = np.radians(az_deg)
    el = np.radians(el_deg)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sofa", type=pathlib.Path,
                        default=ROOT.parent / "shared" / "data" / "MIT_KEMAR_normal_pinna.sofa")
    parser.add_argument("--out", type=pathlib.Path,
                        default=ROOT / "server" / "acoustics" / "data" / "kemar_hrir_16k.bin")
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

    measured = unit_vectors(source[:, 0], source[:, 1])
    azimuths = np.arange(0, 360, AZIMUTH_STEP_DEG, dtype=np.float64)
    table = np.zeros((len(ELEVATIONS_DEG), len(azimuths), 2, TAPS))
    fade = 0.5 + 0.5 * np.cos(np.linspace(0.0, np.pi, FADE_TAPS))
    for e, elevation in enumerate(ELEVATIONS_DEG):
        for a, azimuth in enumerate(azimuths):
            target = unit_vectors(azimuth, elevation)
            nearest = int(np.argmax(measured @ target))
            resampled = resample_poly(irs[nearest], RATE_OUT, rate_in, axis=-1)
            hrir = resampled[:, :TAPS].copy()
            hrir[:, TAPS - FADE_TAPS:] *= fade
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
