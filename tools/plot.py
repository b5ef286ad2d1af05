#!/usr/bin/python3
"""Turn liebeam outputs into PNGs (matplotlib from Debian's python3-matplotlib).

    tools/plot.py energy      DIR   # DIR/energy.csv      -> DIR/energy.png
    tools/plot.py spectrum    DIR   # DIR/*.wav (+ modes)  -> DIR/spectrum.png
    tools/plot.py spectrogram DIR   # DIR/*.wav            -> DIR/spectrogram.png
    tools/plot.py shapes      DIR   # DIR/trajectory.csv   -> DIR/shapes.png
    tools/plot.py pitch       DIR   # DIR/*.wav            -> DIR/pitch.png (fundamental over time)
    tools/plot.py vtk         DIR   # DIR/trajectory.pvd   -> DIR/vtk.png (3-D, the section frames' d2)
    tools/plot.py all         DIR   # every plot whose input is in DIR

Options: --wav FILE (default: the only/first *.wav in DIR), --channel K,
--modes FILE (modes.json of `liebeam modes`; default DIR/modes.json; its
transverse frequencies are marked on the spectrum), --fmax HZ, --count N
(snapshots), --component y|z (displacement shown by `shapes`), --out FILE.

Energy: relative error (total(t) - total(0)) / max(kinetic + potential), the
quantity of summary.json. Spectrum: |FFT| in dB of the Hann-windowed channel,
normalised to its peak. Pitch: the fundamental tracked frame by frame
(Hann window, quadratic interpolation of the log-magnitude peak near --f0,
default the strongest peak below 1 kHz), in cents relative to its last frame.
WAV files are read here (float32 or 16/24/32-bit PCM)
without scipy.
"""

import argparse
import csv
import glob
import json
import os
import struct
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def fail(msg):
    print(f"plot.py: error: {msg}", file=sys.stderr)
    sys.exit(2)


def read_wav(path):
    """(rate, samples[frames, channels]) of a RIFF/WAVE file."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        fail(f"{path}: not a WAV file")
    pos, fmt, frames = 12, None, None
    while pos + 8 <= len(data):
        cid, size = data[pos:pos + 4], struct.unpack("<I", data[pos + 4:pos + 8])[0]
        body = data[pos + 8:pos + 8 + size]
        if cid == b"fmt ":
            tag, channels, rate = struct.unpack("<HHI", body[:8])
            bits = struct.unpack("<H", body[14:16])[0]
            if tag == 0xFFFE and len(body) >= 26:  # WAVE_FORMAT_EXTENSIBLE
                tag = struct.unpack("<H", body[24:26])[0]
            fmt = (tag, channels, rate, bits)
        elif cid == b"data":
            frames = body
        pos += 8 + size + (size & 1)
    if fmt is None or frames is None:
        fail(f"{path}: no fmt/data chunk")
    tag, channels, rate, bits = fmt
    if tag == 3 and bits == 32:
        x = np.frombuffer(frames, dtype="<f4").astype(float)
    elif tag == 3 and bits == 64:
        x = np.frombuffer(frames, dtype="<f8").astype(float)
    elif tag == 1 and bits == 16:
        x = np.frombuffer(frames, dtype="<i2") / 2.0**15
    elif tag == 1 and bits == 32:
        x = np.frombuffer(frames, dtype="<i4") / 2.0**31
    elif tag == 1 and bits == 24:
        b = np.frombuffer(frames, dtype=np.uint8).reshape(-1, 3).astype(np.int32)
        v = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        v = np.where(v >= 2**23, v - 2**24, v)
        x = v / 2.0**23
    else:
        fail(f"{path}: unsupported WAV format tag {tag}, {bits} bits")
    return rate, x.reshape(-1, channels)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        fail(f"{path}: no data rows")
    head = rows[0]
    cols = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)
    return {h: cols[:, i] for i, h in enumerate(head)}


def find_wav(args):
    if args.wav:
        return args.wav
    wavs = sorted(glob.glob(os.path.join(args.dir, "*.wav")))
    if not wavs:
        fail(f"no *.wav in {args.dir} (give --wav)")
    return wavs[0]


def out_path(args, name):
    return args.out or os.path.join(args.dir, name)


def plot_energy(args):
    path = os.path.join(args.dir, "energy.csv")
    if not os.path.exists(path):
        fail(f"{path} not found (run `liebeam simulate --out {args.dir}`)")
    e = read_csv(path)
    ref = np.max(e["kinetic"] + e["potential"])
    err = (e["total"] - e["total"][0]) / (ref if ref > 0 else 1.0)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(e["t"], err, lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("(E(t) − E(0)) / max(K+V)")
    ax.set_title("relative energy error")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    dst = out_path(args, "energy.png")
    fig.savefig(dst, dpi=110)
    return dst


def predicted_partials(args):
    path = args.modes or os.path.join(args.dir, "modes.json")
    if not os.path.exists(path):
        return []
    with open(path) as f:
        m = json.load(f)
    return [fr for fr, k in zip(m["frequencies_hz"], m["kinds"]) if k == "transverse"]


def plot_spectrum(args):
    wav = find_wav(args)
    rate, x = read_wav(wav)
    if args.channel >= x.shape[1]:
        fail(f"{wav} has {x.shape[1]} channel(s); --channel {args.channel}")
    s = x[:, args.channel]
    w = np.hanning(len(s))
    spec = np.abs(np.fft.rfft(s * w))
    spec_db = 20 * np.log10(spec / max(spec.max(), 1e-300) + 1e-12)
    f = np.fft.rfftfreq(len(s), 1.0 / rate)
    fmax = args.fmax or min(rate / 2, 6000)
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.plot(f, spec_db, lw=0.7, label=os.path.basename(wav))
    partials = [p for p in predicted_partials(args) if p <= fmax]
    for i, p in enumerate(partials):
        ax.axvline(p, color="C3", lw=0.6, ls="--", alpha=0.7,
                   label="modes (transverse)" if i == 0 else None)
    ax.set_xlim(0, fmax)
    ax.set_ylim(-120, 5)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("dB (peak = 0)")
    ax.set_title(f"spectrum, channel {args.channel}")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    dst = out_path(args, "spectrum.png")
    fig.savefig(dst, dpi=110)
    return dst


def plot_spectrogram(args):
    wav = find_wav(args)
    rate, x = read_wav(wav)
    s = x[:, min(args.channel, x.shape[1] - 1)]
    nfft = 2048 if len(s) >= 4096 else max(64, 2 ** int(np.log2(max(len(s) // 2, 64))))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.specgram(s, NFFT=nfft, Fs=rate, noverlap=nfft * 3 // 4, cmap="magma", vmin=-160)
    ax.set_ylim(0, args.fmax or min(rate / 2, 6000))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title("spectrogram")
    fig.tight_layout()
    dst = out_path(args, "spectrogram.png")
    fig.savefig(dst, dpi=110)
    return dst


def plot_shapes(args):
    path = os.path.join(args.dir, "trajectory.csv")
    if not os.path.exists(path):
        fail(f"{path} not found")
    tr = read_csv(path)
    times = np.unique(tr["t"])
    picks = times[np.linspace(0, len(times) - 1, min(args.count, len(times))).astype(int)]
    comp = args.component
    fig, ax = plt.subplots(figsize=(8, 3.8))
    for t in picks:
        sel = tr["t"] == t
        order = np.argsort(tr["node"][sel])
        ax.plot(tr["x"][sel][order], tr[comp][sel][order], lw=1, label=f"t = {t:.4g} s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel(f"{comp} [m]")
    ax.set_title("shape snapshots")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    dst = out_path(args, "shapes.png")
    fig.savefig(dst, dpi=110)
    return dst


def plot_pitch(args):
    wav = find_wav(args)
    rate, x = read_wav(wav)
    s = x[:, min(args.channel, x.shape[1] - 1)]
    frame = 8192 if len(s) >= 4 * 8192 else max(256, 2 ** int(np.log2(max(len(s) // 4, 256))))
    hop = frame // 4
    if len(s) < 2 * frame:
        fail(f"{wav}: too short for a pitch track ({len(s)} samples)")
    f = np.fft.rfftfreq(frame, 1.0 / rate)
    win = np.hanning(frame)
    f0 = args.f0
    if not f0:
        spec = np.abs(np.fft.rfft(s[:frame] * win))
        band = (f > 20) & (f < 1000)
        f0 = f[band][np.argmax(spec[band])]
    times, freqs = [], []
    for start in range(0, len(s) - frame, hop):
        spec = np.log(np.abs(np.fft.rfft(s[start:start + frame] * win)) + 1e-300)
        lo, hi = np.searchsorted(f, 0.85 * f0), np.searchsorted(f, 1.15 * f0)
        k = lo + int(np.argmax(spec[lo:hi]))
        a, b, c = spec[k - 1], spec[k], spec[k + 1]
        delta = 0.5 * (a - c) / (a - 2 * b + c)
        times.append((start + frame / 2) / rate)
        freqs.append((k + delta) * rate / frame)
    freqs = np.array(freqs)
    cents = 1200 * np.log2(freqs / freqs[-1])
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(times, cents, lw=1.2)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"cents re {freqs[-1]:.2f} Hz")
    ax.set_title("pitch of the fundamental")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    dst = out_path(args, "pitch.png")
    fig.savefig(dst, dpi=110)
    return dst


def read_vtp(path):
    """(time, {array name: (tuples x components) array}) of a .vtp frame."""
    import xml.etree.ElementTree as ET
    root = ET.parse(path).getroot()
    arrays = {}
    for a in root.iter("DataArray"):
        name = a.get("Name")
        values = np.array(a.text.split(), dtype=float)
        arrays[name] = values.reshape(-1, int(a.get("NumberOfComponents", "1")))
    return float(arrays["TimeValue"][0, 0]), arrays


def read_pvd(path):
    """[(timestep, .vtp path)] of a ParaView collection."""
    import xml.etree.ElementTree as ET
    base = os.path.dirname(path)
    return [(float(d.get("timestep")), os.path.join(base, d.get("file")))
            for d in ET.parse(path).getroot().iter("DataSet")]


def plot_vtk(args):
    path = os.path.join(args.dir, "trajectory.pvd")
    if not os.path.exists(path):
        fail(f"{path} not found (simulate with --set output.vtk=true)")
    frames = read_pvd(path)
    if not frames:
        fail(f"{path} lists no frames")
    picks = [frames[i] for i in np.linspace(0, len(frames) - 1, min(args.count, len(frames))).astype(int)]
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    colours = plt.cm.viridis(np.linspace(0, 1, len(picks)))
    span = 0
    shapes = []
    for (t, f), c in zip(picks, colours):
        _, a = read_vtp(f)
        r = a["points"]
        span = max(span, np.ptp(r, axis=0).max())
        shapes.append((t, r, a["d2"], c))
    for t, r, d2, c in shapes:
        ax.plot(r[:, 0], r[:, 1], r[:, 2], color=c, lw=2, label=f"t = {t:.3g} s")
        tick = 0.04 * span * d2  # the section's d2 director: shows the twist and the frame
        for p, q in zip(r, r + tick):
            ax.plot([p[0], q[0]], [p[1], q[1]], [p[2], q[2]], color=c, lw=0.8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("beam from trajectory.pvd (centre line, d2 directors)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    dst = out_path(args, "vtk.png")
    fig.savefig(dst, dpi=110)
    return dst


PLOTS = {"energy": plot_energy, "spectrum": plot_spectrum,
         "spectrogram": plot_spectrogram, "shapes": plot_shapes,
         "pitch": plot_pitch, "vtk": plot_vtk}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=list(PLOTS) + ["all"])
    p.add_argument("dir")
    p.add_argument("--wav")
    p.add_argument("--channel", type=int, default=0)
    p.add_argument("--modes")
    p.add_argument("--fmax", type=float)
    p.add_argument("--f0", type=float, help="pitch: approximate fundamental [Hz]")
    p.add_argument("--count", type=int, default=6)
    p.add_argument("--component", choices=["y", "z"], default="y")
    p.add_argument("--out")
    args = p.parse_args()
    if not os.path.isdir(args.dir):
        fail(f"{args.dir} is not a folder")
    if args.what == "all":
        if args.out:
            fail("--out applies to one plot, not 'all'")
        done = []
        have_wav = args.wav or glob.glob(os.path.join(args.dir, "*.wav"))
        for name, needs in (("energy", "energy.csv"), ("shapes", "trajectory.csv"),
                            ("vtk", "trajectory.pvd")):
            if os.path.exists(os.path.join(args.dir, needs)):
                done.append(PLOTS[name](args))
        if have_wav:
            done += [plot_spectrum(args), plot_spectrogram(args), plot_pitch(args)]
        if not done:
            fail(f"nothing to plot in {args.dir}")
    else:
        done = [PLOTS[args.what](args)]
    for d in done:
        print(d)


if __name__ == "__main__":
    main()
