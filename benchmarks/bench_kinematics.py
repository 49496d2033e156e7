"""Generated-C kinematics and CRBA of Talos against pinocchio's C++, in one process.

Measured quantities
-------------------
* kinematics: placements and LOCAL_WORLD_ALIGNED Jacobians of the 8 frames of
  ``talos.FRAMES``, the centre of mass and its Jacobian, in one call of the
  generated ``talos_kinematics``; pinocchio does the same with
  ``computeJointJacobians`` (forward kinematics included),
  ``updateFramePlacements``, 8 x ``getFrameJacobian`` and
  ``jacobianCenterOfMass`` on the joint Jacobians already computed.
* crba: the generated ``talos_crba`` (full symmetric M) against ``crba``
  (pinocchio fills the upper triangle only).
* rnea (shown alongside, no target): ``talos_rnea`` against ``rnea``.

How each side is timed
----------------------
Generated C: compiled (gcc -O2 -shared -fPIC) with a tiny C harness that loops
over the generated function between two reads of a monotonic clock; loaded
with ctypes, so the loop runs in C with neither Python nor casadi in between.

pinocchio, two readings in this same process:

1. C++: when Eigen's headers are found (``EIGEN3_INCLUDE_DIR``, the cmeel
   prefix of the cmeel-eigen wheel, /usr/include/eigen3), a C++ harness
   includes pinocchio's headers (the installed ``pin`` wheel's), builds the
   same Talos model (joints, placements, inertias and frames written out from
   the Python model, checked against it below), loops over the same calls and
   is loaded with ctypes. Compiled with g++ -O3 -DNDEBUG (a release build),
   once: the library is cached in benchmarks/out/ (about a minute to build).
2. bindings: the Python calls timed, minus the time of the same calls on a
   one-joint model (the bindings' own cost). This misses the bindings' cost
   that grows with the model (copying 38x38 matrices out), so it is reported
   but the ratio uses the C++ reading whenever there is one.

Every figure is the best of several repeats (shared machines drift).
Run: ``python benchmarks/bench_kinematics.py`` (under a minute once cached).
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.metadata
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from cosot.models.robot import codegen, symbolic, talos
sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe as machine  # noqa: E402

REPEATS = 7
TARGET_SECONDS_PER_REPEAT = 0.15
QUANTITIES = ("kinematics", "crba", "rnea")
TARGETED = ("kinematics", "crba")   # the <= 2x target; rnea is shown alongside
CACHE = Path(__file__).resolve().parent / "out"

C_HARNESS = r"""
#include <stdlib.h>
#include <time.h>
#include "talos_bench.h"

typedef int (*eval_fn)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*work_fn)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);
typedef const casadi_int* (*sparsity_fn)(casadi_int);

static double now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return 1e9 * (double) t.tv_sec + (double) t.tv_nsec;
}

/* Calls f `iters` times cycling over n_samples configurations q[nq]; the other
   inputs (v, a) point at `va`. Returns ns per call. */
static double loop(eval_fn f, work_fn work, sparsity_fn sp_out, casadi_int n_in, casadi_int n_out,
                   const double* qs, int nq, int n_samples, const double* va, long iters) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  double start, stop;
  long k;
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = calloc((size_t) sz_arg, sizeof *arg);
  res = calloc((size_t) sz_res, sizeof *res);
  iw = calloc((size_t) sz_iw + 1, sizeof *iw);
  w = calloc((size_t) sz_w + 1, sizeof *w);
  for (i = 1; i < n_in; ++i) arg[i] = va;
  for (i = 0; i < n_out; ++i) {
    /* casadi's compact pattern: {nrow, ncol, 1} if dense, else {nrow, ncol, colind..., row...} */
    const casadi_int* sp = sp_out(i);
    casadi_int nnz = sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]];
    res[i] = calloc((size_t) nnz, sizeof **res);
  }
  start = now_ns();
  for (k = 0; k < iters; ++k) {
    arg[0] = qs + (k % n_samples) * nq;
    f(arg, res, iw, w, 0);
  }
  stop = now_ns();
  for (i = 0; i < n_out; ++i) free(res[i]);
  free(arg); free(res); free(iw); free(w);
  return (stop - start) / (double) iters;
}

#define BENCH(fn) \
  double bench_##fn(const double* qs, int nq, int n_samples, const double* va, long iters) { \
    return loop(fn, fn##_work, fn##_sparsity_out, fn##_n_in(), fn##_n_out(), qs, nq, n_samples, va, iters); \
  }

BENCH(talos_kinematics)
BENCH(talos_crba)
BENCH(talos_rnea)
"""

CXX_HARNESS = r"""
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <chrono>
#include <memory>
#include <vector>
using namespace pinocchio;

namespace {
struct Bench {
  Model model;
  std::unique_ptr<Data> data;
  std::vector<FrameIndex> frames;
  std::vector<Data::Matrix6x> jacobians;
  Bench() {
@MODEL@
    data.reset(new Data(model));
    jacobians.assign(frames.size(), Data::Matrix6x::Zero(6, model.nv));
  }
  void kinematics(const Eigen::Map<const Eigen::VectorXd>& q) {
    computeJointJacobians(model, *data, q);
    updateFramePlacements(model, *data);
    for (std::size_t k = 0; k < frames.size(); ++k)
      getFrameJacobian(model, *data, frames[k], LOCAL_WORLD_ALIGNED, jacobians[k]);
    jacobianCenterOfMass(model, *data, false);
  }
};
Bench& bench() { static Bench b; return b; }
}

extern "C" double pin_bench(int which, const double* qs, int nq, int n_samples, const double* va, long iters) {
  Bench& b = bench();
  Eigen::Map<const Eigen::VectorXd> v(va, b.model.nv);
  auto start = std::chrono::steady_clock::now();
  for (long k = 0; k < iters; ++k) {
    Eigen::Map<const Eigen::VectorXd> q(qs + (k % n_samples) * nq, nq);
    if (which == 0) b.kinematics(q);
    else if (which == 1) crba(b.model, *b.data, q);
    else rnea(b.model, *b.data, q, v, v);
  }
  std::chrono::duration<double, std::nano> spent = std::chrono::steady_clock::now() - start;
  return spent.count() / (double) iters;
}

/* For the check against the Python model: M (upper triangle), frame Jacobians, Jcom, tau. */
extern "C" void pin_eval(const double* q_in, const double* va, double* mass, double* jacs, double* jcom, double* tau) {
  Bench& b = bench();
  const int nv = b.model.nv;
  Eigen::Map<const Eigen::VectorXd> q(q_in, b.model.nq), v(va, nv);
  b.kinematics(q);
  for (std::size_t k = 0; k < b.frames.size(); ++k)
    Eigen::Map<Data::Matrix6x>(jacs + 6 * nv * k, 6, nv) = b.jacobians[k];
  Eigen::Map<Data::Matrix3x>(jcom, 3, nv) = b.data->Jcom;
  Eigen::Map<Eigen::MatrixXd>(mass, nv, nv) = crba(b.model, *b.data, q);
  Eigen::Map<Eigen::VectorXd>(tau, nv) = rnea(b.model, *b.data, q, v, v);
}
"""


def harness_velocity(nv: int) -> np.ndarray:
    """The fixed v (also used as a) fed to every rnea call."""
    return 0.01 * (np.arange(nv) % 17) - 0.08


def first_line(cmd: list[str]) -> str:
    out = subprocess.run(cmd, capture_output=True, text=True, check=False).stdout
    return out.splitlines()[0] if out else f"{cmd[0]} (unknown version)"


def bind(lib: ctypes.CDLL, name: str, restype, *argtypes):
    fn = getattr(lib, name)
    fn.restype, fn.argtypes = restype, list(argtypes)
    return fn


DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def ptr(array: np.ndarray):
    return array.ctypes.data_as(DOUBLE_P)


# --- generated C --------------------------------------------------------------

def build_generated(folder: Path) -> tuple[ctypes.CDLL, Path, float, float, int]:
    """Generate and compile; return the library, its path, generation and compile
    times [s] and the generated source size [bytes]."""
    start = time.perf_counter()
    generated = codegen.generate_c(symbolic.talos().functions(QUANTITIES), folder, "talos_bench")
    gen_seconds = time.perf_counter() - start
    (folder / "harness.c").write_text(C_HARNESS)
    lib = folder / "libtalos_bench.so"
    cmd = ["gcc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(generated.source), str(folder / "harness.c"), "-lm"]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(lib)), lib, gen_seconds, time.perf_counter() - start, generated.source.stat().st_size


def time_loop(loop, qs: np.ndarray, va: np.ndarray) -> float:
    """Best time per call of a compiled loop(qs, nq, n_samples, va, iters) -> ns [us]."""
    flat = np.ascontiguousarray(qs, dtype=float)
    per_call_ns = loop(ptr(flat), qs.shape[1], qs.shape[0], ptr(va), 1000)
    iters = max(1000, int(TARGET_SECONDS_PER_REPEAT * 1e9 / per_call_ns))
    return min(loop(ptr(flat), qs.shape[1], qs.shape[0], ptr(va), iters) for _ in range(REPEATS)) * 1e-3


# --- pinocchio's C++ ------------------------------------------------------------

def cmeel_prefix() -> Path:
    """The cmeel prefix holding pinocchio's headers and libpinocchio_default.so."""
    for rel in importlib.metadata.distribution("libpinocchio").files or ():
        if rel.as_posix().endswith("include/pinocchio/config.hpp"):
            return Path(rel.locate()).resolve().parents[2]
    return Path(pin.__file__).resolve().parents[4]


def eigen_include() -> Path | None:
    prefix = cmeel_prefix()
    for folder in (os.environ.get("EIGEN3_INCLUDE_DIR"), prefix / "include" / "eigen3",
                   "/usr/include/eigen3", "/usr/local/include/eigen3"):
        if folder and (Path(folder) / "Eigen" / "Core").is_file():
            return Path(folder)
    return None


def model_source(mdl, frame_names) -> str:
    """C++ statements rebuilding ``mdl`` (joints, placements, inertias) and the frames."""
    def mat(m):
        return "(Eigen::Matrix3d() << " + ", ".join(repr(float(x)) for x in np.asarray(m).ravel()) + ").finished()"

    def vec(v):
        return "Eigen::Vector3d(" + ", ".join(repr(float(x)) for x in v) + ")"

    lines = []
    for idx in range(1, mdl.njoints):
        kind = mdl.joints[idx].shortname()
        if kind not in ("JointModelFreeFlyer", "JointModelRX", "JointModelRY", "JointModelRZ"):
            raise ValueError(f"the C++ baseline cannot rebuild joint type {kind}")
        place, inertia = mdl.jointPlacements[idx], mdl.inertias[idx]
        lines.append(f"    model.addJoint({mdl.parents[idx]}, {kind}(), SE3({mat(place.rotation)}, "
                     f"{vec(place.translation)}), \"{mdl.names[idx]}\");")
        lines.append(f"    model.appendBodyToJoint({idx}, Inertia({inertia.mass!r}, {vec(inertia.lever)}, "
                     f"{mat(inertia.inertia)}), SE3::Identity());")
    for name in frame_names:
        frame = mdl.frames[mdl.getFrameId(name)]
        lines.append(f"    frames.push_back(model.addFrame(Frame(\"{name}\", {frame.parentJoint}, 0, "
                     f"SE3({mat(frame.placement.rotation)}, {vec(frame.placement.translation)}), OP_FRAME)));")
    return "\n".join(lines)


def build_pinocchio_cxx(mdl, frame_names) -> tuple[ctypes.CDLL | None, str]:
    """The C++ baseline library (cached), or None and the reason it is missing."""
    eigen = eigen_include()
    if eigen is None:
        return None, "Eigen headers not found (set EIGEN3_INCLUDE_DIR or pip install cmeel-eigen)"
    prefix = cmeel_prefix()
    source = CXX_HARNESS.replace("@MODEL@", model_source(mdl, frame_names))
    flags = ["-O3", "-DNDEBUG", "-std=c++17", "-shared", "-fPIC", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
             "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
             "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
             f"-I{prefix / 'include'}", f"-I{eigen}"]
    key = hashlib.sha256("\n".join([source, *flags, pin.__version__, first_line(["g++", "--version"])])
                         .encode()).hexdigest()[:16]
    lib = CACHE / f"pinocchio_bench_{key}.so"
    if not lib.is_file():
        CACHE.mkdir(parents=True, exist_ok=True)
        src = CACHE / f"pinocchio_bench_{key}.cpp"
        src.write_text(source)
        print("building the pinocchio C++ baseline (once, about a minute) ...", flush=True)
        cmd = ["g++", *flags, "-o", str(lib) + ".tmp", str(src), f"-L{prefix / 'lib'}", "-lpinocchio_default",
               f"-Wl,-rpath,{prefix / 'lib'}"]
        run = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if run.returncode != 0:
            return None, f"g++ failed on the pinocchio harness: {run.stderr.strip().splitlines()[-1:]}"
        os.replace(str(lib) + ".tmp", lib)
    return ctypes.CDLL(str(lib)), f"g++ -O3 -DNDEBUG against pinocchio {pin.__version__} headers, {eigen}"


def check_pinocchio_cxx(cxx: ctypes.CDLL, mdl, q: np.ndarray, frame_ids: list[int]) -> float:
    """Max relative difference between the C++ baseline's model and the Python one."""
    nv = mdl.nv
    va = harness_velocity(nv)
    mass, jacs = np.zeros((nv, nv), order="F"), np.zeros(6 * nv * len(frame_ids))
    jcom, tau = np.zeros(3 * nv), np.zeros(nv)
    bind(cxx, "pin_eval", None, *[DOUBLE_P] * 6)(ptr(q), ptr(va), ptr(mass), ptr(jacs), ptr(jcom), ptr(tau))
    data = mdl.createData()
    pin.computeJointJacobians(mdl, data, q)
    pin.updateFramePlacements(mdl, data)
    err = max(np.abs(jacs[6 * nv * k:6 * nv * (k + 1)].reshape(nv, 6).T
                     - pin.getFrameJacobian(mdl, data, fid, pin.LOCAL_WORLD_ALIGNED)).max()
              for k, fid in enumerate(frame_ids))
    err = max(err, np.abs(jcom.reshape(nv, 3).T - pin.jacobianCenterOfMass(mdl, data, False)).max())
    upper = np.triu(pin.crba(mdl, data, q))
    err = max(err, np.abs(np.triu(mass) - upper).max() / np.abs(upper).max())
    ref = pin.rnea(mdl, data, q, va, va)
    return float(max(err, np.abs(tau - ref).max() / np.abs(ref).max()))


# --- pinocchio through its Python bindings -----------------------------------------

def pinocchio_calls(mdl, q: np.ndarray, frame_ids: list[int]) -> dict:
    data = mdl.createData()
    lwa = pin.LOCAL_WORLD_ALIGNED
    v = harness_velocity(mdl.nv)

    def kinematics():
        pin.computeJointJacobians(mdl, data, q)       # forward kinematics + joint Jacobians
        pin.updateFramePlacements(mdl, data)
        for fid in frame_ids:
            pin.getFrameJacobian(mdl, data, fid, lwa)
        pin.jacobianCenterOfMass(mdl, data, False)    # com + Jcom from the joint Jacobians

    return {"kinematics": kinematics, "crba": lambda: pin.crba(mdl, data, q),
            "rnea": lambda: pin.rnea(mdl, data, q, v, v)}


def one_joint_model():
    """The smallest model every call accepts: the cost of its calls is the bindings' own."""
    mdl = pin.Model()
    joint = mdl.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "joint")
    mdl.appendBodyToJoint(joint, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    return mdl, mdl.addBodyFrame("body", joint, pin.SE3.Identity(), 0)


def best_of(fn) -> float:
    """Best mean time per call over REPEATS runs [us]."""
    start, n = time.perf_counter(), 0
    while time.perf_counter() - start < 0.02:
        fn()
        n += 1
    iters = max(50, int(TARGET_SECONDS_PER_REPEAT * n / (time.perf_counter() - start)))
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(iters):
            fn()
        best = min(best, (time.perf_counter() - start) / iters)
    return best * 1e6


def time_bindings(mdl, q, frame_ids) -> dict[str, float]:
    """{quantity: python-side time minus the bindings' fixed cost} [us]."""
    tiny, tiny_frame = one_joint_model()
    calls = pinocchio_calls(mdl, q, frame_ids)
    idle = pinocchio_calls(tiny, np.zeros(1), [tiny_frame] * len(frame_ids))
    return {name: best_of(calls[name]) - best_of(idle[name]) for name in QUANTITIES}


def check_generated(lib: Path, q: np.ndarray, frame_ids: list[int]) -> float:
    """Max relative |generated C - pinocchio| over what the benchmark computes."""
    import casadi as cs

    mdl = talos.model()
    data = mdl.createData()
    pin.computeJointJacobians(mdl, data, q)
    pin.updateFramePlacements(mdl, data)
    kin = cs.external("talos_kinematics", str(lib)).call({"q": q})
    lwa = pin.LOCAL_WORLD_ALIGNED
    err = 0.0
    for key, fid in zip(talos.FRAMES, frame_ids):
        err = max(err, np.abs(np.array(kin[f"{key}_pos"]).ravel() - data.oMf[fid].translation).max(),
                  np.abs(np.array(kin[f"{key}_jac"]) - pin.getFrameJacobian(mdl, data, fid, lwa)).max())
    err = max(err, np.abs(np.array(kin["com_jac"]) - pin.jacobianCenterOfMass(mdl, data, False)).max())
    upper = pin.crba(mdl, data, q)
    mass = np.array(cs.external("talos_crba", str(lib))(q))
    err = max(err, np.abs(np.triu(mass) - np.triu(upper)).max() / np.abs(upper).max())
    v = harness_velocity(mdl.nv)
    tau = pin.rnea(mdl, data, q, v, v)
    gen = np.array(cs.external("talos_rnea", str(lib))(q, v, v)).ravel()
    return float(max(err, np.abs(gen - tau).max() / np.abs(tau).max()))


def main() -> int:
    mdl = talos.model()
    frame_ids = [mdl.getFrameId(name) for name in talos.FRAMES.values()]
    rng = np.random.default_rng(7)
    quats = rng.normal(size=(16, 4))
    qs = np.hstack([rng.uniform(-1.0, 1.0, (16, 3)), quats / np.linalg.norm(quats, axis=1, keepdims=True),
                    rng.uniform(mdl.lowerPositionLimit[7:], mdl.upperPositionLimit[7:], (16, 32))])
    va = harness_velocity(mdl.nv)

    print(f"machine : {machine()}")
    print(f"compiler: {first_line(['gcc', '--version'])}; pinocchio {pin.__version__}; "
          f"python {sys.version.split()[0]}")
    cxx, cxx_note = build_pinocchio_cxx(mdl, list(talos.FRAMES.values()))
    print(f"baseline: pinocchio C++ {'(' + cxx_note + ')' if cxx else 'unavailable: ' + cxx_note}")
    if cxx is not None:
        print(f"check   : C++ baseline model vs Python model, max relative difference "
              f"{check_pinocchio_cxx(cxx, mdl, qs[0], frame_ids):.1e}")
    with tempfile.TemporaryDirectory(prefix="cosot-bench-kin-") as tmp:
        dll, lib, gen_s, cc_s, size = build_generated(Path(tmp))
        print(f"generated {', '.join('talos_' + n for n in QUANTITIES)}: {size / 1024:.0f} KiB of C, "
              f"generation {gen_s:.2f} s, gcc -O2 {cc_s:.1f} s")
        err = check_generated(lib, qs[0], frame_ids)
        print(f"check   : generated C vs pinocchio, max relative difference {err:.1e}")
        c_times = {n: time_loop(bind(dll, f"bench_talos_{n}", ctypes.c_double, DOUBLE_P, ctypes.c_int,
                                     ctypes.c_int, DOUBLE_P, ctypes.c_long), qs, va) for n in QUANTITIES}
    cxx_times = {}
    if cxx is not None:
        loop = bind(cxx, "pin_bench", ctypes.c_double, ctypes.c_int, DOUBLE_P, ctypes.c_int, ctypes.c_int,
                    DOUBLE_P, ctypes.c_long)
        cxx_times = {n: time_loop(lambda *a, k=k: loop(k, *a), qs, va) for k, n in enumerate(QUANTITIES)}
    py_times = time_bindings(mdl, qs[0], frame_ids)

    print()
    print("kinematics = 8 frame placements + 8 LOCAL_WORLD_ALIGNED Jacobians + CoM + Jcom, one call")
    print(f"{'quantity':<12}{'generated C':>13}{'pinocchio C++':>15}{'(bindings - cost)':>19}{'ratio':>8}")
    worst = 0.0
    for name in QUANTITIES:
        base = cxx_times.get(name, py_times[name])
        ratio = c_times[name] / base
        if name in TARGETED:
            worst = max(worst, ratio)
        cxx_col = f"{cxx_times[name]:.2f} us" if name in cxx_times else "-"
        print(f"{name:<12}{c_times[name]:>10.2f} us{cxx_col:>15}{py_times[name]:>16.2f} us{ratio:>7.2f}x")
    print()
    print(f"ratio = generated C / pinocchio {'C++' if cxx_times else '(bindings - cost)'}; target <= 2x for "
          f"kinematics and crba -> worst {worst:.2f}x ({'met' if worst <= 2.0 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
