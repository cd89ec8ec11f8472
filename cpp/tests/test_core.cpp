// smic C++ tests: the step and the run loop allocate nothing, runs are bitwise deterministic
// (repeated, reset, concurrent threads), failures are reported with the right step, time and
// component, and bad sizes throw instead of aborting.
//
// Usage: smic_cpp_tests CASE...   (case files from cpp/tests/make_case.py; exit 0 = all passed)
//
// No test framework: CHECK counts failures and the exit code is their number (capped at 125).
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <new>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "smic/data.hpp"
#include "smic/lanes.hpp"
#include "smic/model.hpp"
#include "smic/step.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define SMIC_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SMIC_TEST_ASAN 1
#endif
#endif
#ifdef SMIC_TEST_ASAN
// from <sanitizer/allocator_interface.h>, which not every toolchain installs
extern "C" int __sanitizer_install_malloc_and_free_hooks(
    void (*malloc_hook)(const volatile void*, std::size_t),
    void (*free_hook)(const volatile void*));
#endif

// ------------------------------------------------------------------ counting allocator
// Every global operator new is counted while g_counting is set.  Under ASan a malloc hook also
// counts every heap allocation (Eigen's aligned_malloc and C code call malloc directly).
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_new{0};
std::atomic<long> g_heap{0};

inline void note_new() {
  if (g_counting.load(std::memory_order_relaxed)) g_new.fetch_add(1, std::memory_order_relaxed);
}
void* plain_alloc(std::size_t n) {
  note_new();
  void* p = std::malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
void* aligned_alloc_or_throw(std::size_t n, std::align_val_t al) {
  note_new();
  std::size_t a = static_cast<std::size_t>(al);
  if (a < sizeof(void*)) a = sizeof(void*);
  void* p = nullptr;
  if (posix_memalign(&p, a, n ? n : 1) != 0) throw std::bad_alloc();
  return p;
}

#ifdef SMIC_TEST_ASAN
void heap_hook(const volatile void*, std::size_t) {
  if (g_counting.load(std::memory_order_relaxed)) g_heap.fetch_add(1, std::memory_order_relaxed);
}
void free_hook(const volatile void*) {}
#endif

/// Counts allocations between construction and `stop()` (single-threaded regions only).
struct AllocCounter {
  AllocCounter() {
    g_new = 0;
    g_heap = 0;
    g_counting = true;
  }
  void stop() { g_counting = false; }
  long news() const { return g_new.load(); }
  long heap() const { return g_heap.load(); }
  ~AllocCounter() { g_counting = false; }
};
}  // namespace

void* operator new(std::size_t n) { return plain_alloc(n); }
void* operator new[](std::size_t n) { return plain_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try { return plain_alloc(n); } catch (...) { return nullptr; }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try { return plain_alloc(n); } catch (...) { return nullptr; }
}
void* operator new(std::size_t n, std::align_val_t a) { return aligned_alloc_or_throw(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return aligned_alloc_or_throw(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

// ------------------------------------------------------------------ tiny test runner
namespace {
int g_failed = 0;
int g_checks = 0;
std::string g_context;  // case and group, printed with every failure

#define CHECK(cond, ...)                                                                   \
  do {                                                                                     \
    ++g_checks;                                                                            \
    if (!(cond)) {                                                                         \
      ++g_failed;                                                                          \
      std::fprintf(stderr, "FAIL %s:%d [%s] %s", __FILE__, __LINE__, g_context.c_str(), #cond); \
      std::fprintf(stderr, " " __VA_ARGS__);                                               \
      std::fprintf(stderr, "\n");                                                          \
    }                                                                                      \
  } while (0)

template <class F>
bool throws_invalid_argument(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument&) {
    return true;
  } catch (...) {
    return false;
  }
  return false;
}

// ------------------------------------------------------------------ case files
struct Case {
  std::string file;
  std::string model;
  smic::RunOptions opts;  // the scenario's options exactly as smic.prepare made them
};

// "model NAME" on the first line, then RunOptions.to_text() (make_case.py)
Case load_case(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open case file " + path);
  Case c;
  c.file = path;
  std::string first, key;
  std::getline(in, first);
  std::istringstream ls(first);
  if (!(ls >> key >> c.model) || key != "model")
    throw std::runtime_error(path + ":1: expected 'model NAME'");
  std::ostringstream rest;
  rest << in.rdbuf();
  c.opts = smic::from_text(rest.str(), path);
  return c;
}

/// A Data made as cpp/bindings/module.cpp makes it (smic::make_run_data), reset to t = 0.
smic::Data make_case_data(const smic::Model& model, const Case& c) {
  smic::Data d = smic::make_run_data(model, c.opts);
  smic::check(model, d);
  smic::reset(model, d, d.x0.data());
  return d;
}

struct Recording {
  std::vector<double> t, out;
  std::int64_t rows = 0;
  smic::Status status = smic::Status::kOk;
  std::int64_t fail_step = -1;
  double fail_time = 0.0;
  int fail_index = -1;
  std::vector<double> x;  // final (or failed) state
};

Recording run(const smic::Model& model, smic::Data& d, std::int64_t nsteps, int record_every) {
  Recording r;
  const std::int64_t cap = smic::record_rows(nsteps, record_every);
  r.t.assign(cap, 0.0);
  r.out.assign(cap * model.nchan(), 0.0);
  r.rows = smic::simulate(model, d, nsteps, record_every, r.t.data(), r.out.data(), cap);
  r.status = d.status;
  r.fail_step = d.fail_step;
  r.fail_time = d.fail_time;
  r.fail_index = d.fail_index;
  r.x = d.x;
  return r;
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

bool all_finite(const double* x, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i])) return false;
  return true;
}

// steps of the short runs (RK4 at the scenario dt); the full case horizon for the determinism
std::int64_t short_steps(const Case& c) {
  const std::int64_t n = c.opts.nsteps;
  return n < 2000 ? n : 2000;
}

// ------------------------------------------------------------------ tests
void test_rhs_finite(const smic::Model& model, const Case& c) {
  smic::Data d = make_case_data(model, c);
  std::vector<double> xdot(model.nx), aux(model.naux);
  CHECK(smic::rhs(model, d, 0.0, d.x.data(), xdot.data(), aux.data()), "rhs reported an error");
  CHECK(all_finite(d.x.data(), d.x.size()), "initial state not finite");
  CHECK(all_finite(xdot.data(), xdot.size()), "xdot(0) not finite");
  CHECK(all_finite(aux.data(), aux.size()), "aux(0) not finite");
}

void test_step_allocates_nothing(const smic::Model& model, const Case& c) {
  const char* integ[] = {"rk4", "heun", "semi_implicit_euler"};
  const char* ctrl[] = {"continuous", "zero_order_hold", "fixed"};
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      for (int variant = 0; variant < 3; ++variant) {  // flexible general, nominal, rigid
        Case cc = c;
        cc.opts.integrator = static_cast<smic::Integrator>(i);
        cc.opts.control = static_cast<smic::ControlMode>(k);
        cc.opts.hold_every = k == 1 ? 5 : 1;
        cc.opts.plant = variant == 2 ? smic::PlantVariant::kRigid : smic::PlantVariant::kFlexible;
        cc.opts.nominal = variant == 1;
        smic::Data d = make_case_data(model, cc);
        const int nsteps = 300;
        int done = 0;
        AllocCounter count;
        for (; done < nsteps; ++done)
          if (smic::step(model, d) != smic::Status::kOk) break;
        count.stop();
        const char* vname = variant == 0 ? "general" : variant == 1 ? "nominal" : "rigid";
        CHECK(count.news() == 0, "%s/%s/%s: %ld operator new calls in %d steps", integ[i],
              ctrl[k], vname, count.news(), done);
        CHECK(count.heap() == 0, "%s/%s/%s: %ld heap allocations in %d steps", integ[i], ctrl[k],
              vname, count.heap(), done);
        if (variant != 2)  // the rigid plant starts off its equilibrium; only allocation counts
          CHECK(done == nsteps, "%s/%s/%s: stopped at step %d with status %s", integ[i], ctrl[k],
                vname, done, smic::to_string(d.status));
        CHECK(d.t == static_cast<double>(d.nstep) * d.dt, "time drifted from n dt");
      }
}

void test_simulate_allocates_nothing(const smic::Model& model, const Case& c) {
  smic::Data d = make_case_data(model, c);
  const std::int64_t nsteps = short_steps(c);
  const int rec = 1;
  const std::int64_t cap = smic::record_rows(nsteps, rec);
  std::vector<double> t(cap), out(cap * model.nchan());
  AllocCounter count;
  const std::int64_t rows = smic::simulate(model, d, nsteps, rec, t.data(), out.data(), cap);
  count.stop();
  CHECK(count.news() == 0, "%ld operator new calls in simulate(%lld steps)", count.news(),
        static_cast<long long>(nsteps));
  CHECK(count.heap() == 0, "%ld heap allocations in simulate", count.heap());
  CHECK(d.status == smic::Status::kOk, "status %s", smic::to_string(d.status));
  CHECK(rows == cap, "rows %lld of %lld", static_cast<long long>(rows),
        static_cast<long long>(cap));
  CHECK(all_finite(out.data(), out.size()), "recorded values not finite");
}

void test_deterministic_repeat_and_reset(const smic::Model& model, const Case& c) {
  const std::int64_t nsteps = c.opts.nsteps;
  const int rec = c.opts.record_every;
  smic::Data d1 = make_case_data(model, c), d2 = make_case_data(model, c);
  Recording a = run(model, d1, nsteps, rec), b = run(model, d2, nsteps, rec);
  CHECK(a.status == smic::Status::kOk, "status %s", smic::to_string(a.status));
  CHECK(same_bits(a.out, b.out) && same_bits(a.t, b.t), "two fresh Data differ");
  // the same Data again after reset (nothing of the first run may leak into the second)
  smic::reset(model, d1, c.opts.x0.data());
  Recording a2 = run(model, d1, nsteps, rec);
  CHECK(same_bits(a.out, a2.out), "a run after reset differs from the first");
}

void test_deterministic_threads(const smic::Model& model, const Case& c) {
  const std::int64_t nsteps = short_steps(c);
  smic::Data ref_d = make_case_data(model, c);
  const Recording ref = run(model, ref_d, nsteps, 1);
  const int nthreads = 4, repeats = 3;
  std::vector<int> mismatches(nthreads, 0);
  std::vector<std::thread> pool;
  for (int k = 0; k < nthreads; ++k)
    pool.emplace_back([&, k] {
      for (int r = 0; r < repeats; ++r) {
        smic::Data d = make_case_data(model, c);  // one Data per thread; the Model is shared
        const Recording got = run(model, d, nsteps, 1);
        if (!same_bits(got.out, ref.out) || got.status != ref.status) ++mismatches[k];
      }
    });
  for (auto& th : pool) th.join();
  for (int k = 0; k < nthreads; ++k)
    CHECK(mismatches[k] == 0, "thread %d: %d of %d runs differ from the serial run", k,
          mismatches[k], repeats);
}

// `cols`: recorded columns that must be finite (nchan; nx when the bound is so large that
// quadratic aux channels such as the energy may overflow although the state is finite)
void check_failure(const smic::Model& model, const Recording& r, int rec, double dt,
                   double bound, const char* what, int cols) {
  const int nx = model.nx, nc = model.nchan();
  CHECK(r.status != smic::Status::kOk, "%s: the run did not fail", what);
  if (r.status == smic::Status::kOk) return;
  CHECK(r.fail_step >= 1, "%s: fail_step %lld", what, static_cast<long long>(r.fail_step));
  CHECK(r.fail_time == static_cast<double>(r.fail_step) * dt, "%s: fail_time %.17g != %lld dt",
        what, r.fail_time, static_cast<long long>(r.fail_step));
  // rows: the initial state and every record_every-th step before the failed one
  CHECK(r.rows == (r.fail_step - 1) / rec + 1, "%s: %lld rows for a failure at step %lld", what,
        static_cast<long long>(r.rows), static_cast<long long>(r.fail_step));
  for (std::int64_t i = 0; i < r.rows; ++i) {
    CHECK(all_finite(r.out.data() + i * nc, cols), "%s: kept row %lld has non-finite values",
          what, static_cast<long long>(i));
    CHECK(r.t[i] == static_cast<double>(i * rec) * dt, "%s: time of row %lld", what,
          static_cast<long long>(i));
    for (int j = 0; j < nx; ++j)
      if (!(std::abs(r.out[i * nc + j]) <= bound)) {
        CHECK(false, "%s: kept row %lld component %d beyond the bound", what,
              static_cast<long long>(i), j);
        break;
      }
  }
  CHECK(r.fail_index >= 0 && r.fail_index < nc, "%s: fail_index %d", what, r.fail_index);
  if (r.fail_index < 0 || r.fail_index >= nc) return;
  if (r.fail_index >= nx) {  // a non-finite output (aux channel) of a finite, in-bound state
    CHECK(r.status == smic::Status::kNonFinite, "%s: aux failure with status %s", what,
          smic::to_string(r.status));
    for (int j = 0; j < nx; ++j)
      CHECK(std::isfinite(r.x[j]) && std::abs(r.x[j]) <= bound, "%s: state %d = %g", what, j,
            r.x[j]);
    return;
  }
  const double xf = r.x[r.fail_index];
  if (r.status == smic::Status::kNonFinite) {
    CHECK(!std::isfinite(xf), "%s: component %d = %g is finite", what, r.fail_index, xf);
  } else {
    CHECK(r.status == smic::Status::kStateBound, "%s: status %s", what, smic::to_string(r.status));
    CHECK(std::isfinite(xf) && std::abs(xf) > bound, "%s: component %d = %g within the bound",
          what, r.fail_index, xf);
  }
  for (int j = 0; j < r.fail_index; ++j)  // it is the FIRST failing component
    CHECK(std::isfinite(r.x[j]) && std::abs(r.x[j]) <= bound, "%s: earlier component %d = %g",
          what, j, r.x[j]);
}

void test_failure_is_reported(const smic::Model& model, const Case& c) {
  for (int rec : {1, 3}) {
    Case cc = c;
    cc.opts.dt = 0.2;  // far beyond every stability limit
    smic::Data d = make_case_data(model, cc);
    const Recording r = run(model, d, 2000, rec);
    check_failure(model, r, rec, 0.2, d.state_bound, rec == 1 ? "dt=0.2 rec=1" : "dt=0.2 rec=3",
                  model.nchan());
  }
  {  // a huge bound: the state overflows to inf/nan instead
    Case cc = c;
    cc.opts.dt = 0.2;
    cc.opts.state_bound = 1e300;
    smic::Data d = make_case_data(model, cc);
    const Recording r = run(model, d, 100000, 1);
    check_failure(model, r, 1, 0.2, 1e300, "dt=0.2 bound=1e300", model.nx);
  }
  {  // a NaN initial velocity fails before the first step; nothing is recorded
    Case cc = c;
    const int nq = model.nq;
    cc.opts.x0[nq] = std::nan("");
    smic::Data d = make_case_data(model, cc);
    const Recording r = run(model, d, 10, 1);
    CHECK(r.status == smic::Status::kNonFinite, "NaN x0: status %s", smic::to_string(r.status));
    CHECK(r.fail_step == 0, "NaN x0: fail_step %lld", static_cast<long long>(r.fail_step));
    CHECK(r.rows == 0, "NaN x0: %lld rows", static_cast<long long>(r.rows));
  }
}

// DLS ratio r = s^2 / (s^2 + k_m) of every recorded sample (s = aux channel jac.sigma_min)
std::vector<double> dls_ratios(const smic::Model& model, const Recording& r, int sigma,
                               double k_m) {
  std::vector<double> out;
  for (std::int64_t i = 0; i < r.rows; ++i) {
    const double s = r.out[i * model.nchan() + model.nx + sigma], s2 = s * s;
    out.push_back(s2 + k_m > 0.0 ? s2 / (s2 + k_m) : 0.0);
  }
  return out;
}

void test_ill_conditioned_is_reported(const smic::Model& model, const Case& c) {
  if (model.aux_sigma_min < 0 || model.pc_k_m < 0) {
    CHECK(false, "model %s has no jac.sigma_min channel or no k_m in pc", model.name.c_str());
    return;
  }
  const int sigma = model.aux_sigma_min;
  const std::int64_t nsteps = short_steps(c);
  for (int rec : {1, 7}) {
    // the run without the check, then a threshold between r(0) and the smallest r of the run,
    // so that the first sample below it is inside the run
    smic::Data d0 = make_case_data(model, c);
    const Recording ref = run(model, d0, nsteps, rec);
    CHECK(ref.status == smic::Status::kOk, "rec=%d: reference run status %s", rec,
          smic::to_string(ref.status));
    const double k_m = d0.pc[model.pc_k_m];
    const std::vector<double> r = dls_ratios(model, ref, sigma, k_m);
    double r_min = r[0];
    for (double v : r) r_min = v < r_min ? v : r_min;
    CHECK(r_min < r[0], "rec=%d: r never drops below r(0) = %.17g; no threshold to test", rec,
          r[0]);
    if (!(r_min < r[0])) return;
    const double thr = 0.5 * (r[0] + r_min);
    std::int64_t first = 0;
    while (!(r[first] < thr)) ++first;  // exists: r_min < thr
    Case cc = c;
    cc.opts.min_dls_ratio = thr;
    smic::Data d = make_case_data(model, cc);
    const std::int64_t cap = smic::record_rows(nsteps, rec);
    Recording got;
    got.t.assign(cap, 0.0);
    got.out.assign(cap * model.nchan(), 0.0);
    AllocCounter count;
    got.rows = smic::simulate(model, d, nsteps, rec, got.t.data(), got.out.data(), cap);
    count.stop();
    CHECK(count.news() == 0 && count.heap() == 0, "rec=%d: %ld news, %ld heap allocations", rec,
          count.news(), count.heap());
    CHECK(d.status == smic::Status::kIllConditioned, "rec=%d: status %s", rec,
          smic::to_string(d.status));
    CHECK(std::string(smic::to_string(d.status)) == "ill-conditioned task Jacobian",
          "name %s", smic::to_string(d.status));
    CHECK(d.fail_step == first * rec, "rec=%d: fail_step %lld, first sample below %.17g is "
          "step %lld", rec, static_cast<long long>(d.fail_step), thr,
          static_cast<long long>(first * rec));
    CHECK(d.fail_time == static_cast<double>(d.fail_step) * d.dt, "rec=%d: fail_time", rec);
    CHECK(d.fail_index == model.nx + sigma, "rec=%d: fail_index %d", rec, d.fail_index);
    CHECK(d.fail_value == ref.out[first * model.nchan() + model.nx + sigma],
          "rec=%d: fail_value %.17g", rec, d.fail_value);
    CHECK(got.rows == first, "rec=%d: %lld rows kept, expected %lld", rec,
          static_cast<long long>(got.rows), static_cast<long long>(first));
    // the kept samples are exactly those of the unchecked run (the check changes nothing else)
    const std::size_t n = static_cast<std::size_t>(got.rows) * model.nchan();
    CHECK(n <= ref.out.size() &&
              std::memcmp(got.out.data(), ref.out.data(), n * sizeof(double)) == 0,
          "rec=%d: kept rows differ from the unchecked run", rec);
  }
}

void test_bad_sizes_throw(const smic::Model& model, const Case& c) {
  const smic::Data good = make_case_data(model, c);
  auto bad = [&](auto mutate) {
    smic::Data d = good;
    mutate(d);
    return throws_invalid_argument([&] { smic::check(model, d); });
  };
  CHECK(bad([](smic::Data& d) { d.p.pop_back(); }), "short p accepted");
  CHECK(bad([](smic::Data& d) { d.pm.push_back(1.0); }), "long pm accepted");
  CHECK(bad([](smic::Data& d) { d.pc.clear(); }), "empty pc accepted");
  CHECK(bad([](smic::Data& d) { d.pe.pop_back(); }), "short pe accepted");
  CHECK(bad([](smic::Data& d) { d.x.push_back(0.0); }), "long x accepted");
  CHECK(bad([](smic::Data& d) { d.F_d.pop_back(); }), "short F_d accepted");
  CHECK(bad([](smic::Data& d) { d.dt = 0.0; }), "dt = 0 accepted");
  CHECK(bad([](smic::Data& d) { d.dt = std::nan(""); }), "dt = nan accepted");
  CHECK(bad([](smic::Data& d) { d.dt = INFINITY; }), "dt = inf accepted");
  CHECK(bad([](smic::Data& d) { d.hold_every = 0; }), "hold_every = 0 accepted");
  CHECK(bad([&](smic::Data& d) { d.blends.push_back({model.m, 0.0, 1.0, 1.0}); }),
        "blend row m accepted");
  CHECK(bad([](smic::Data& d) { d.blends.push_back({-1, 0.0, 1.0, 1.0}); }), "blend row -1");
  CHECK(bad([](smic::Data& d) { d.blends.push_back({0, 0.0, 1.0, 0.0}); }), "blend T = 0");
  CHECK(bad([](smic::Data& d) { d.blends.push_back({0, 0.0, 1.0, std::nan("")}); }),
        "blend T = nan accepted");
  CHECK(bad([](smic::Data& d) {
          smic::Blend b{0, 0.0, 1.0, 1.0};
          b.kind = 7;
          d.blends.push_back(b);
        }),
        "blend kind 7 accepted");
  CHECK(bad([](smic::Data& d) { d.min_dls_ratio = 1.0; }), "min_dls_ratio = 1 accepted");
  CHECK(bad([](smic::Data& d) { d.min_dls_ratio = -0.1; }), "min_dls_ratio = -0.1 accepted");
  CHECK(bad([](smic::Data& d) { d.min_dls_ratio = std::nan(""); }), "min_dls_ratio = nan");
  CHECK(bad([](smic::Data& d) { d.integrator = static_cast<smic::Integrator>(3); }),
        "integrator 3 accepted");
  CHECK(bad([](smic::Data& d) { d.control = static_cast<smic::ControlMode>(-1); }),
        "control -1 accepted");
  CHECK(bad([](smic::Data& d) { d.road_kind = static_cast<smic::RoadKind>(3); }),
        "road_kind 3 accepted");
  CHECK(bad([](smic::Data& d) { d.plant = static_cast<smic::PlantVariant>(2); }),
        "plant 2 accepted");
  CHECK(bad([](smic::Data& d) { d.nsteps = -1; }), "nsteps = -1 accepted");
  CHECK(bad([](smic::Data& d) { d.record_every = 0; }), "record_every = 0 accepted");
  CHECK(bad([](smic::Data& d) { d.state_bound = std::nan(""); }), "state_bound = nan accepted");
  CHECK(bad([](smic::Data& d) { d.x0.pop_back(); }), "short x0 accepted");
  CHECK(bad([](smic::Data& d) { d.u_fixed.push_back(0.0); }), "long u_fixed accepted");
  // the message names the field, the value and what is allowed
  try {
    smic::Data d = good;
    d.dt = -1.0;
    smic::check(model, d);
    CHECK(false, "dt = -1 accepted");
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()) == "RunOptions.dt = -1: must be finite and > 0 [s]",
          "message: %s", e.what());
  }
  // the text serialisation round-trips every field exactly, and rejects what it cannot read
  CHECK(smic::to_text(smic::from_text(smic::to_text(c.opts))) == smic::to_text(c.opts),
        "to_text / from_text do not round-trip");
  CHECK(throws_invalid_argument([] { smic::from_text("no_such_field 1 0"); }),
        "unknown record accepted");
  CHECK(throws_invalid_argument([] { smic::from_text("dt 2 1e-4"); }), "short record accepted");
  CHECK(throws_invalid_argument([] { smic::from_text("nsteps 1 2.5"); }),
        "fractional nsteps accepted");
  CHECK(throws_invalid_argument([] { smic::from_text("blends 4 0 0 1 1"); }),
        "blend record of 4 values accepted");
  CHECK(throws_invalid_argument([] { smic::get_model("no-such-model"); }),
        "unknown model name did not throw");
  try {
    smic::get_model("no-such-model");
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find(model.name) != std::string::npos,
          "the message does not list the registered models: %s", e.what());
  }
}

// a sink that keeps the last sample (the lane test compares it with the scalar run's)
class LastSample final : public smic::SampleSink {
 public:
  explicit LastSample(const smic::Model& model) : row(model.nchan()) {}
  void operator()(double t_, const double* x, const double* aux) override {
    const std::size_t nx = row.size() - static_cast<std::size_t>(naux);
    std::memcpy(row.data(), x, nx * sizeof(double));
    std::memcpy(row.data() + nx, aux, naux * sizeof(double));
    t = t_;
    ++n;
  }
  std::vector<double> row;
  int naux = 0;
  double t = -1.0;
  long n = 0;
};

// The lane stepper (cpp/src/lanes.cpp) for every lane width the model carries (a build with
// SMIC_LANES=ON): W lanes of the case with different dt, one lane idle for the second half;
// stepping and sampling (eval_aux + take_sample) allocate nothing, and every lane's state and
// last sample equal the scalar `step` / `sample_state` of the same run bit for bit, for each
// integrator x control mode x plant variant.  Prints "no lane forms" and checks nothing else
// when the build has none (the default build).
void test_lanes_allocate_nothing_and_equal_step(const smic::Model& model, const Case& c) {
  const std::vector<int> widths = smic::lane_widths(model);
  if (widths.empty()) {
    std::printf("     (%s: no lane forms in this build)\n", model.name.c_str());
    return;
  }
  const char* integ[] = {"rk4", "heun", "semi_implicit_euler"};
  const char* ctrl[] = {"continuous", "zero_order_hold", "fixed"};
  const int nsteps = 120, every = 5;
  for (int W : widths)
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k)
        for (int variant = 0; variant < 3; ++variant) {
          smic::LaneStepper stepper(model, W);
          std::vector<smic::Data> d, ref;
          std::vector<LastSample> sink, ref_sink;
          for (int l = 0; l < W; ++l) {
            Case cc = c;
            cc.opts.integrator = static_cast<smic::Integrator>(i);
            cc.opts.control = static_cast<smic::ControlMode>(k);
            cc.opts.hold_every = k == 1 ? 5 : 1;
            cc.opts.plant = variant == 2 ? smic::PlantVariant::kRigid
                                         : smic::PlantVariant::kFlexible;
            cc.opts.nominal = variant == 1;
            cc.opts.dt = c.opts.dt * (1.0 + 0.25 * l);  // each lane its own step
            d.push_back(make_case_data(model, cc));
            ref.push_back(make_case_data(model, cc));
            sink.emplace_back(model);
            ref_sink.emplace_back(model);
            sink.back().naux = ref_sink.back().naux = model.naux;
          }
          std::vector<smic::Data*> dp(W);
          for (int l = 0; l < W; ++l) {
            dp[l] = &d[l];
            stepper.load(l, d[l]);
          }
          std::vector<unsigned char> active(W, 1), want(W, 0);
          long steps[8] = {0, 0, 0, 0, 0, 0, 0, 0};
          AllocCounter count;
          for (int s = 1; s <= nsteps; ++s) {
            if (s == nsteps / 2) active[W - 1] = 0;  // an idle lane: the others go on
            stepper.step(dp.data(), active.data());
            bool any = false;
            for (int l = 0; l < W; ++l) {
              if (!active[l]) continue;
              ++steps[l];
              if (d[l].status != smic::Status::kOk) active[l] = 0;  // failed: stops here
              want[l] = active[l] && s % every == 0;
              any = any || want[l];
            }
            if (any && stepper.eval_aux(dp.data(), want.data()))
              for (int l = 0; l < W; ++l)
                if (want[l]) {
                  smic::take_sample(model, d[l], sink[l]);
                  if (d[l].status != smic::Status::kOk) active[l] = 0;
                }
          }
          count.stop();
          for (int l = 0; l < W; ++l) stepper.store(l, d[l]);  // a resident lane's state
          const char* vname = variant == 0 ? "general" : variant == 1 ? "nominal" : "rigid";
          CHECK(count.news() == 0 && count.heap() == 0,
                "W=%d %s/%s/%s: %ld operator new, %ld heap allocations", W, integ[i], ctrl[k],
                vname, count.news(), count.heap());
          for (int l = 0; l < W; ++l) {  // the scalar run of the same lane
            smic::Data& r = ref[l];
            for (long s = 1; s <= steps[l]; ++s) {
              if (smic::step(model, r) != smic::Status::kOk) break;
              if (s % every == 0) smic::sample_state(model, r, ref_sink[l]);
              if (r.status != smic::Status::kOk) break;
            }
            CHECK(r.nstep == d[l].nstep && r.status == d[l].status,
                  "W=%d %s/%s/%s lane %d: step %lld status %s, scalar %lld %s", W, integ[i],
                  ctrl[k], vname, l, static_cast<long long>(d[l].nstep),
                  smic::to_string(d[l].status), static_cast<long long>(r.nstep),
                  smic::to_string(r.status));
            CHECK(same_bits(r.x, d[l].x), "W=%d %s/%s/%s lane %d: state differs from step", W,
                  integ[i], ctrl[k], vname, l);
            CHECK(same_bits(ref_sink[l].row, sink[l].row) && ref_sink[l].n == sink[l].n &&
                      ref_sink[l].t == sink[l].t,
                  "W=%d %s/%s/%s lane %d: samples differ from sample_state", W, integ[i],
                  ctrl[k], vname, l);
          }
          if (variant != 2)  // the rigid plant starts off its equilibrium (may diverge)
            CHECK(sink[0].n == nsteps / every, "W=%d %s/%s/%s: %ld samples", W, integ[i],
                  ctrl[k], vname, sink[0].n);
        }
}

struct Group {
  const char* name;
  void (*fn)(const smic::Model&, const Case&);
};
const Group kGroups[] = {
    {"rhs_finite", test_rhs_finite},
    {"step_allocates_nothing", test_step_allocates_nothing},
    {"simulate_allocates_nothing", test_simulate_allocates_nothing},
    {"deterministic_repeat_and_reset", test_deterministic_repeat_and_reset},
    {"deterministic_threads", test_deterministic_threads},
    {"failure_is_reported", test_failure_is_reported},
    {"ill_conditioned_is_reported", test_ill_conditioned_is_reported},
    {"bad_sizes_throw", test_bad_sizes_throw},
    {"lanes_allocate_nothing_and_equal_step", test_lanes_allocate_nothing_and_equal_step},
};
}  // namespace

int main(int argc, char** argv) {
#ifdef SMIC_TEST_ASAN
  __sanitizer_install_malloc_and_free_hooks(heap_hook, free_hook);
  std::printf("smic_cpp_tests: AddressSanitizer on (every heap allocation is counted)\n");
#else
  std::printf("smic_cpp_tests: counting operator new only (build with ASan to count malloc)\n");
#endif
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s CASE...  (write cases with cpp/tests/make_case.py)\n", argv[0]);
    return 2;
  }
  {  // the counter sees allocations (else "allocates nothing" would prove nothing)
    g_context = "allocation counter";
    AllocCounter count;
    auto* v = new std::vector<double>(16, 1.0);
    void* volatile raw = std::malloc(64);
    count.stop();
    std::free(raw);
    delete v;
    CHECK(count.news() == 2, "counted %ld operator new calls, expected 2", count.news());
#ifdef SMIC_TEST_ASAN
    CHECK(count.heap() >= 3, "counted %ld heap allocations, expected >= 3", count.heap());
#endif
  }
  {  // consistency of the registered models
    g_context = "registry";
    const auto names = smic::list_models();
    CHECK(!names.empty(), "no models registered");
    for (const auto& n : names) {
      const smic::Model& m = smic::get_model(n);
      CHECK(m.nx == m.nq + m.nv + 2 * m.m, "%s: nx", n.c_str());
      CHECK(m.nslow == m.nv - m.ny, "%s: nslow", n.c_str());
    }
  }
  for (int a = 1; a < argc; ++a) {
    Case c;
    try {
      c = load_case(argv[a]);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "FAIL %s\n", e.what());
      ++g_failed;
      continue;
    }
    const smic::Model& model = smic::get_model(c.model);
    for (const Group& g : kGroups) {
      g_context = std::string(argv[a]) + " " + g.name;
      const int before = g_failed;
      try {
        g.fn(model, c);
      } catch (const std::exception& e) {
        ++g_failed;
        std::fprintf(stderr, "FAIL [%s] unexpected exception: %s\n", g_context.c_str(), e.what());
      }
      std::printf("%-4s %s\n", g_failed == before ? "ok" : "FAIL", g_context.c_str());
    }
  }
  std::printf("smic_cpp_tests: %d checks, %d failed\n", g_checks, g_failed);
  return g_failed > 125 ? 125 : g_failed;
}
