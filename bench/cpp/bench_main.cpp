// smic C++ microbenchmarks (issue 6): every generated function, the right-hand side with the
// reference, one closed-loop step per integrator, 1 s runs, a batch of 1 s runs on 1 and 2
// threads, and (optional) MuJoCo's passive RK4 step of the same mechanism.  Model and Data are created outside the timed loops.
//
//   smic_bench --fixture FILE [--repetitions R] [--min-time S] [--filter REGEX] [--json OUT]
//              [--mjcf bench/mjcf/model1_passive.xml] [--list]
//
// FILE comes from `python -m smic_bench.fixture` (bench/python): the default scenario exactly as
// smic.prepare() makes it.  `python bench/run.py` builds, writes the fixture and runs this.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "fixture.hpp"
#include "harness.hpp"
#include "smic/data.hpp"
#include "smic/model.hpp"
#include "smic/step.hpp"

#ifdef SMIC_BENCH_MUJOCO
#include <mujoco/mujoco.h>
#endif
#if __has_include("smic/batch.hpp")
#include "smic/batch.hpp"
#define SMIC_BENCH_BATCH 1
#endif

#ifndef SMIC_BENCH_BUILD_TYPE
#define SMIC_BENCH_BUILD_TYPE "unknown"
#endif
#ifndef SMIC_BENCH_C_FLAGS
#define SMIC_BENCH_C_FLAGS "unknown"
#endif
#ifndef SMIC_BENCH_CXX_FLAGS
#define SMIC_BENCH_CXX_FLAGS "unknown"
#endif
#ifndef SMIC_BENCH_GEN_FLAGS
#define SMIC_BENCH_GEN_FLAGS "unknown"
#endif
#ifndef SMIC_BENCH_COMPILER
#define SMIC_BENCH_COMPILER "unknown"
#endif

using smic_bench::Fixture;
using smic_bench::Options;
using smic_bench::Registry;

namespace {

[[noreturn]] void usage(const char* msg) {
  std::fprintf(stderr,
               "error: %s\nusage: smic_bench --fixture FILE [--repetitions R] [--min-time S] "
               "[--filter REGEX] [--json OUT] [--mjcf FILE] [--list]\n",
               msg);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage((a + " needs a value").c_str());
      return argv[++i];
    };
    if (a == "--fixture") o.fixture = value();
    else if (a == "--repetitions") o.repetitions = std::atoi(value().c_str());
    else if (a == "--min-time") o.min_time = std::atof(value().c_str());
    else if (a == "--filter") o.filter = value();
    else if (a == "--json") o.json = value();
    else if (a == "--mjcf") o.mjcf = value();
    else if (a == "--list") o.list = true;
    else usage(("unknown option " + a).c_str());
  }
  if (o.fixture.empty()) usage("--fixture is required");
  if (o.repetitions < 1) usage("--repetitions must be >= 1");
  if (!(o.min_time > 0)) usage("--min-time must be > 0 seconds");
  return o;
}

// ---- one generated function on the fixture's inputs -------------------------------------------
struct FnCtx {
  const smic::FunctionEntry* f = nullptr;
  std::vector<std::vector<double>> in, out;
  std::vector<const double*> arg;
  std::vector<double*> res;
  std::vector<int> iw;
  std::vector<double> w;
  int rc = 0;
};

std::unique_ptr<FnCtx> make_fn_ctx(const smic::Model& model, const Fixture& fx, int fi) {
  auto c = std::make_unique<FnCtx>();
  const smic::FunctionEntry& f = model.functions[fi];
  c->f = &f;
  for (int i = 0; i < f.n_in; ++i)
    c->in.push_back(fx.get("fn." + std::string(f.name) + "." + std::to_string(i), f.in_sizes[i]));
  for (int i = 0; i < f.n_out; ++i) c->out.emplace_back(static_cast<std::size_t>(f.out_rows[i]) * f.out_cols[i]);
  c->arg.assign(std::max(model.sz_arg, f.n_in), nullptr);
  c->res.assign(std::max(model.sz_res, f.n_out), nullptr);
  for (int i = 0; i < f.n_in; ++i) c->arg[i] = c->in[i].data();
  for (int i = 0; i < f.n_out; ++i) c->res[i] = c->out[i].data();
  c->iw.assign(std::max(model.sz_iw, 1), 0);
  c->w.assign(std::max(model.sz_w, 1), 0.0);
  return c;
}

// ---- closed-loop step: restart from the initial state every `cycle` steps --------------------
struct StepCtx {
  const smic::Model* model = nullptr;
  smic::Data d;
  std::vector<double> x_start;  // state after reset (Z_c(0) included)
  std::int64_t cycle = 0;       // steps of the scenario (8 s): contact is part of every cycle
  std::int64_t restarts = 0;

  void restart() {
    d.x = x_start;
    d.t = 0.0;
    d.nstep = 0;
    d.status = smic::Status::kOk;
    ++restarts;
  }
};

std::unique_ptr<StepCtx> make_step_ctx(const smic::Model& model, const Fixture& fx,
                                       smic::Integrator integ) {
  auto c = std::make_unique<StepCtx>();
  c->model = &model;
  c->d = smic_bench::make_scenario_data(model, fx);
  c->d.integrator = integ;
  smic::reset(model, c->d, fx.options.x0.data());
  c->x_start = c->d.x;
  c->cycle = fx.options.nsteps;
  return c;
}

// ---- 1 s run through smic::simulate (reset + loop + recording), as the binding does ----------
struct RunCtx {
  const smic::Model* model = nullptr;
  smic::Data d;
  std::vector<double> x0, tout, out;
  std::int64_t nsteps = 0, rows = 0;
  int record_every = 1;
};

std::unique_ptr<RunCtx> make_run_ctx(const smic::Model& model, const Fixture& fx, double seconds,
                                     int record_every) {
  auto c = std::make_unique<RunCtx>();
  c->model = &model;
  c->d = smic_bench::make_scenario_data(model, fx);
  c->x0 = fx.options.x0;
  c->nsteps = static_cast<std::int64_t>(seconds / c->d.dt + 0.5);
  c->record_every = record_every > 0 ? record_every : static_cast<int>(c->nsteps);
  c->rows = smic::record_rows(c->nsteps, c->record_every);
  c->tout.resize(c->rows);
  c->out.resize(static_cast<std::size_t>(c->rows) * model.nchan());
  return c;
}

#ifdef SMIC_BENCH_BATCH
// ---- a batch of identical 1 s runs on the batch runner's pool (metrics off, no trajectories)
struct BatchCtx {
  const smic::Model* model = nullptr;
  smic::RunConfig run;
  int runs = 8, threads = 1;
};

std::unique_ptr<BatchCtx> make_batch_ctx(const smic::Model& model, const Fixture& fx, int runs,
                                         int threads) {
  auto c = std::make_unique<BatchCtx>();
  c->model = &model;
  c->run.options = fx.options;
  c->run.options.nsteps = static_cast<std::int64_t>(1.0 / fx.options.dt + 0.5);
  c->run.options.record_every = static_cast<int>(c->run.options.nsteps);
  c->runs = runs;
  c->threads = threads;
  return c;
}
#endif

#ifdef SMIC_BENCH_MUJOCO
// ---- MuJoCo mj_step (RK4) on the passive model-1 mechanism ------------------------------------
struct MjCtx {
  mjModel* m = nullptr;
  mjData* d = nullptr;
  std::vector<double> qpos0, qvel0;
  std::int64_t n = 0, cycle = 5000;
  ~MjCtx() {
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
  }
  void restart() {
    mj_resetData(m, d);
    for (int i = 0; i < m->nq; ++i) d->qpos[i] = qpos0[i];
    for (int i = 0; i < m->nv; ++i) d->qvel[i] = qvel0[i];
    n = 0;
  }
};

std::unique_ptr<MjCtx> make_mj_ctx(const std::string& xml, const smic::Model& model,
                                   const Fixture& fx) {
  auto c = std::make_unique<MjCtx>();
  char err[1000] = "";
  c->m = mj_loadXML(xml.c_str(), nullptr, err, sizeof err);
  if (!c->m) throw std::runtime_error("MuJoCo cannot load " + xml + ": " + err);
  c->d = mj_makeData(c->m);
  if (c->m->nq != 4 || c->m->nv != 4) throw std::runtime_error(xml + ": expected 4 joints");
  // smic order [y, x, theta1, theta2]; the MJCF tree order is [x, y, theta1, theta2]
  const auto& x0 = fx.options.x0;
  c->qpos0 = {x0[1], x0[0], x0[2], x0[3]};
  c->qvel0 = {x0[5], x0[4], x0[6], x0[7]};
  c->restart();
  return c;
}
#endif

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  Fixture fx;
  try {
    fx = smic_bench::load_fixture(o.fixture);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  const smic::Model& model = smic::get_model(fx.model);
  try {
    smic::validate(model, fx.options);  // fail early: options written for another build
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s: %s\n", o.fixture.c_str(), e.what());
    return 2;
  }
  const std::string hash = smic_bench::model_hash(model);

  Registry reg;
  bool optimized = false, ndebug = false;
#ifdef __OPTIMIZE__
  optimized = true;
#endif
#ifdef NDEBUG
  ndebug = true;
#endif
  reg.context("smic_build_type", SMIC_BENCH_BUILD_TYPE);
  reg.context("smic_c_flags", SMIC_BENCH_C_FLAGS);
  reg.context("smic_cxx_flags", SMIC_BENCH_CXX_FLAGS);
  reg.context("smic_generated_c_flags", SMIC_BENCH_GEN_FLAGS);
  reg.context("smic_compiler", SMIC_BENCH_COMPILER);
  reg.context("smic_optimized", optimized ? "yes" : "no");
  reg.context("smic_ndebug", ndebug ? "yes" : "no");
  reg.context("smic_model", model.name);
  reg.context("smic_model_isa", model.isa);  // the stage functions' instruction-set tier
  reg.context("smic_model_hash", hash);
  reg.context("smic_fixture", o.fixture);
#ifdef SMIC_BENCH_GBENCH
  reg.context("smic_backend", "google-benchmark");
#else
  reg.context("smic_backend", "builtin");
#endif
  if (!optimized || !ndebug)
    std::fprintf(stderr,
                 "WARNING: smic_bench was built without %s%s%s (build type '%s'): the numbers "
                 "are not representative. Configure with -DCMAKE_BUILD_TYPE=Release.\n",
                 optimized ? "" : "optimisation", (!optimized && !ndebug) ? " and " : "",
                 ndebug ? "" : "NDEBUG", SMIC_BENCH_BUILD_TYPE);
  if (!fx.hash.empty() && fx.hash != hash)
    std::fprintf(stderr,
                 "WARNING: the fixture was written by a smic whose generated code differs from "
                 "this build (hash %.12s vs %.12s); reinstall smic or rebuild the benchmarks.\n",
                 fx.hash.c_str(), hash.c_str());

  try {
    // every generated function, on the scenario state in contact
    for (int fi = 0; fi < model.n_functions; ++fi) {
      // lane forms take W-fold inputs the fixture does not hold (measured as sweeps instead);
      // "<f>@<tier>" entries are the instruction-set twins: "fn/<f>" already calls the tier
      // the core chose (Model::isa)
      const std::string fname = model.functions[fi].name;
      if (fname.find(".lanes") != std::string::npos || fname.find('@') != std::string::npos)
        continue;
      make_fn_ctx(model, fx, fi);  // fail early (missing or mis-sized inputs)
      reg.add("fn/" + std::string(model.functions[fi].name),
              [&model, &fx, fi] { return make_fn_ctx(model, fx, fi); },
              [](FnCtx& c) { c.rc |= c.f->eval(c.arg.data(), c.res.data(), c.iw.data(), c.w.data(), 0); });
    }
    // the reference and road profiles alone, and one RHS evaluation as the step calls it
    reg.add("core/reference+road", [&model, &fx] { return make_step_ctx(model, fx, smic::Integrator::kRK4); },
            [](StepCtx& c) {
              c.d.t += 1e-7;  // a new time each call, as in a run
              smic::eval_reference(*c.model, c.d, c.d.t);
              smic::eval_road(*c.model, c.d, c.d.t);
            });
    reg.add("core/rhs", [&model, &fx] { return make_step_ctx(model, fx, smic::Integrator::kRK4); },
            [](StepCtx& c) {
              smic::rhs(*c.model, c.d, c.d.t, c.d.x.data(), c.d.k1.data(), nullptr);
            });
    // THE step, per integrator; 8 s scenario cycles (free motion, contact, steady contact)
    const std::pair<const char*, smic::Integrator> integs[] = {
        {"step/rk4", smic::Integrator::kRK4},
        {"step/heun", smic::Integrator::kHeun},
        {"step/semi_implicit_euler", smic::Integrator::kSemiImplicitEuler}};
    for (const auto& [name, integ] : integs) {
      reg.add(name, [&model, &fx, integ = integ] { return make_step_ctx(model, fx, integ); },
              [](StepCtx& c) {
                if (smic::step(*c.model, c.d) != smic::Status::kOk || c.d.nstep >= c.cycle)
                  c.restart();
              },
              1.0);
    }
    // 1 s runs through smic::simulate: no recording (2 rows) and the default record_every = 5
    for (int rec : {0, 5}) {
      auto mk = [&model, &fx, rec] { return make_run_ctx(model, fx, 1.0, rec); };
      const double steps = static_cast<double>(mk()->nsteps);
      reg.add(rec ? "run/1s_record_every_5" : "run/1s", mk,
              [](RunCtx& c) {
                smic::reset(*c.model, c.d, c.x0.data());
                smic::simulate(*c.model, c.d, c.nsteps, c.record_every, c.tout.data(),
                               c.out.data(), c.rows);
              },
              steps);
    }
#ifdef SMIC_BENCH_BATCH
    // batches: 8 runs of 1 s on 1 and 2 threads of the pool; wall time per run-step (the work
    // runs on the pool's threads), setup of the job and the result vectors included
    for (int threads : {1, 2}) {
      auto mk = [&model, &fx, threads] { return make_batch_ctx(model, fx, 8, threads); };
      const double steps = 8.0 * static_cast<double>(mk()->run.options.nsteps);
      reg.add("batch/8x1s/threads:" + std::to_string(threads), mk,
              [](BatchCtx& c) {
                smic::BatchJob job(*c.model, smic::MetricChannels{}, 0);
                for (int i = 0; i < c.runs; ++i) job.add(c.run);
                job.start(c.threads);
                job.wait();
              },
              steps, /*wall=*/true);
    }
#endif
#ifdef SMIC_BENCH_MUJOCO
    if (!o.mjcf.empty()) {
      make_mj_ctx(o.mjcf, model, fx);
      const std::string xml = o.mjcf;
      reg.add("mujoco/passive_rk4_step", [xml, &model, &fx] { return make_mj_ctx(xml, model, fx); },
              [](MjCtx& c) {
                mj_step(c.m, c.d);
                if (++c.n >= c.cycle) c.restart();
              },
              1.0);
      reg.context("mujoco_version", mj_versionString());
    }
#else
    if (!o.mjcf.empty())
      std::fprintf(stderr, "note: built without MuJoCo (SMIC_BENCH_MUJOCO): --mjcf ignored\n");
#endif
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  if (o.list) {
    for (const auto& n : reg.names()) std::printf("%s\n", n.c_str());
    return 0;
  }
  return reg.run(o, argv[0]);
}
