// smic: batch runner on the persistent pool (see batch.hpp).
#include "smic/batch.hpp"

#include <chrono>
#include <algorithm>
#include <exception>
#include <limits>
#include <optional>
#include <stdexcept>

#include <unistd.h>

namespace smic {

ThreadPool& batch_pool() {
  // Leaked on purpose: joining threads from a static destructor during interpreter shutdown
  // is fragile.  After fork() the child has none of the parent's threads: start a new pool.
  static ThreadPool* pool = nullptr;
  static pid_t owner = 0;
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  if (pool == nullptr || owner != getpid()) {
    pool = new ThreadPool();
    owner = getpid();
  }
  return *pool;
}

namespace {
// feeds the metrics and, on request, keeps every n-th sample
class BatchSink final : public SampleSink {
 public:
  BatchSink(const Model& model, OnlineMetrics& om, RunOutput& out, int traj_every)
      : nx_(model.nx), naux_(model.naux), om_(om), out_(out), every_(traj_every) {}
  void operator()(double t, const double* x, const double* aux) override {
    om_.sample(t, x, aux);
    if (every_ > 0 && n_++ % every_ == 0) {
      out_.traj_t.push_back(t);
      out_.traj.insert(out_.traj.end(), x, x + nx_);
      out_.traj.insert(out_.traj.end(), aux, aux + naux_);
    }
  }

 private:
  int nx_, naux_;
  OnlineMetrics& om_;
  RunOutput& out_;
  int every_;
  std::int64_t n_ = 0;
};
}  // namespace

BatchJob::BatchJob(const Model& model, MetricChannels channels, int traj_every)
    : model_(model), channels_(std::move(channels)), traj_every_(traj_every) {
  if (traj_every < 0) throw std::invalid_argument("traj_every must be >= 0");
  const std::string bad = channels_.invalid(model.nchan());
  if (!bad.empty())
    throw std::invalid_argument("metric channels: " + bad + "; every index must be in [0, " +
                                std::to_string(model.nchan()) + ")");
}

BatchJob::~BatchJob() {
  cancel();
  wait();
}

void BatchJob::add(RunConfig run) {
  if (started_) throw std::logic_error("BatchJob.add: the job has already started");
  const RunOptions& o = run.options;
  validate(model_, o);
  // the last sample of a complete run is at step (nsteps / record_every) * record_every
  run.metric.t_end = static_cast<double>((o.nsteps / o.record_every) * o.record_every) * o.dt;
  runs_.push_back(std::move(run));
}

void BatchJob::start(int threads, int lanes) {
  if (started_) throw std::logic_error("BatchJob.start: already started");
  if (threads < 1) throw std::invalid_argument("threads must be >= 1");
  if (lanes < 0) throw std::invalid_argument("lanes must be >= 0 (0: auto_lane_width)");
  if (lanes == 0) lanes = auto_lane_width(model_);
  if (lanes > 1) {
    const std::vector<int> have = lane_widths(model_);
    if (std::find(have.begin(), have.end(), lanes) == have.end()) {
      std::string list;
      for (int w : have) list += (list.empty() ? "" : ", ") + std::to_string(w);
      throw std::invalid_argument("lanes = " + std::to_string(lanes) + ": model " +
                                  model_.name + " has lane forms of width " +
                                  (list.empty() ? "none" : list) + " (or 1: no lanes)");
    }
  }
  lanes_ = lanes;
  order_.resize(runs_.size());
  for (std::size_t i = 0; i < runs_.size(); ++i) order_[i] = i;
  // lanes share one generated function and integrator: queue the runs grouped by them (stable,
  // so a single-group batch keeps its order)
  if (lanes_ > 1)
    std::stable_sort(order_.begin(), order_.end(),
                     [this](std::size_t a, std::size_t b) { return lane_key(a) < lane_key(b); });
  started_ = true;
  RunOutput blank;
  blank.metrics.assign(channels_.size(), std::numeric_limits<double>::quiet_NaN());
  out_.assign(runs_.size(), blank);  // never-started runs stay cancelled with NaN metrics
  if (runs_.empty()) return;
  const int n = std::min<std::size_t>(threads, runs_.size());
  ThreadPool& pool = batch_pool();
  pool.ensure(n);
  {
    std::lock_guard<std::mutex> lock(mu_);
    active_ = n;
  }
  for (int i = 0; i < n; ++i) pool.submit([this] { work(); });
}

void BatchJob::fail_worker(const char* what) {
  std::lock_guard<std::mutex> lock(mu_);
  if (error_.empty()) error_ = what;  // the first error wins; the job stops
  cancel_.store(true);
}

int BatchJob::lane_key(std::size_t i) const {
  const RunOptions& o = runs_[i].options;
  return 3 * static_cast<int>(o.integrator) + stage_variant(o.plant, o.nominal);  // model.hpp
}

void BatchJob::work() {
  if (lanes_ > 1) return work_lanes();
  try {
    Data d = make_data(model_);  // one Data per worker, reused for all its runs
    OnlineMetrics om(channels_, model_.nx);
    for (;;) {
      if (cancel_.load(std::memory_order_relaxed)) break;
      const std::size_t q = next_.fetch_add(1, std::memory_order_relaxed);
      if (q >= order_.size()) break;
      run_one(order_[q], d, om);
      done_.fetch_add(1, std::memory_order_relaxed);
    }
  } catch (const std::exception& e) {
    fail_worker(e.what());
  } catch (...) {
    fail_worker("unknown error in a batch worker");
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (--active_ == 0) cv_.notify_all();
}

void BatchJob::begin_run(std::size_t i, Data& d, OnlineMetrics& om) {
  const RunConfig& rc = runs_[i];
  const RunOptions& opts = rc.options;
  configure(model_, opts, d);
  reset(model_, d, opts.x0.data());
  om.reset(rc.metric);
  if (traj_every_ > 0) {
    RunOutput& o = out_[i];
    const std::int64_t rows = record_rows(opts.nsteps, opts.record_every) / traj_every_ + 1;
    o.traj_t.reserve(rows);
    o.traj.reserve(rows * model_.nchan());
  }
}

void BatchJob::end_run(std::size_t i, const Data& d, OnlineMetrics& om) {
  RunOutput& o = out_[i];
  const bool complete = d.status == Status::kOk && d.nstep == runs_[i].options.nsteps;
  o.status = d.status != Status::kOk ? d.status : (complete ? Status::kOk : Status::kCancelled);
  o.nstep = d.nstep;
  o.fail_step = d.fail_step;
  o.fail_time = d.fail_time;
  o.fail_index = d.fail_index;
  o.fail_value = d.fail_value;
  om.finish(complete, o.metrics.data());
}

void BatchJob::run_one(std::size_t i, Data& d, OnlineMetrics& om) {
  begin_run(i, d, om);
  const RunOptions& opts = runs_[i].options;
  BatchSink sink(model_, om, out_[i], traj_every_);
  run(model_, d, opts.nsteps, opts.record_every, sink, &cancel_);
  end_run(i, d, om);
}

void BatchJob::work_lanes() {
  // W runs in lockstep; each lane follows THE run loop of step.cpp (`run`): sample at step 0,
  // then step, sample every record_every steps, stop at the first failure, poll the cancel
  // flag every 64 steps.  A lane whose run ends takes the next run of the queue at once.
  constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  try {
    const int W = lanes_;
    LaneStepper stepper(model_, W);
    std::vector<Data> d;
    std::vector<OnlineMetrics> om;
    std::vector<std::optional<BatchSink>> sink(W);  // per lane: it counts the run's samples
    d.reserve(W);
    om.reserve(W);
    std::vector<Data*> dp(W);
    std::vector<std::size_t> run_of(W, kNone);
    std::vector<std::int64_t> next_sample(W, 0);  // per lane: the step of its next sample
    std::vector<unsigned char> active(W, 0), want(W, 0);
    for (int l = 0; l < W; ++l) {
      d.push_back(make_data(model_));
      om.emplace_back(channels_, model_.nx);
      dp[l] = &d[l];
    }
    int key = -1;
    std::size_t pending = kNone;  // a taken run of another key: waits until the lanes drain
    bool exhausted = false;
    auto any_active = [&] {
      for (int l = 0; l < W; ++l)
        if (active[l]) return true;
      return false;
    };
    auto finish = [&](int l) {
      end_run(run_of[l], d[l], om[l]);
      done_.fetch_add(1, std::memory_order_relaxed);
      active[l] = 0;
      run_of[l] = kNone;
    };
    // start the next run in free lane l; false if none may start now
    auto take = [&](int l) -> bool {
      std::size_t i;
      if (pending != kNone) {
        if (any_active() && lane_key(pending) != key) return false;
        i = pending;
        pending = kNone;
      } else {
        const std::size_t q = next_.fetch_add(1, std::memory_order_relaxed);
        if (q >= order_.size()) {
          exhausted = true;
          return false;
        }
        i = order_[q];
        if (any_active() && lane_key(i) != key) {
          pending = i;
          return false;
        }
      }
      key = lane_key(i);
      begin_run(i, d[l], om[l]);
      run_of[l] = i;
      sink[l].emplace(model_, om[l], out_[i], traj_every_);
      Data& dl = d[l];
      const bool ok = dl.status == Status::kOk;  // kInitError from reset: no step, no sample
      if (ok) {
        if (!sample_state(model_, dl, *sink[l])) {
          dl.status = Status::kEvalError;
          dl.fail_step = 0;
        }
      }
      if (dl.status != Status::kOk || runs_[i].options.nsteps == 0) {
        finish(l);
        return true;
      }
      stepper.load(l, dl);
      next_sample[l] = runs_[i].options.record_every;
      active[l] = 1;
      return true;
    };
    for (;;) {
      for (int l = 0; l < W; ++l)
        while (!active[l] && !exhausted && !cancel_.load(std::memory_order_relaxed))
          if (!take(l)) break;
      if (!any_active()) {
        if (pending != kNone && !cancel_.load(std::memory_order_relaxed)) continue;
        break;
      }
      stepper.step(dp.data(), active.data());
      // the lanes due for a sample: their aux channels in one lane call, then each lane's checks
      bool any_sample = false;
      for (int l = 0; l < W; ++l) {
        // the run loop's `s % record_every == 0`, counted (no division per lane and step)
        want[l] = active[l] && d[l].status == Status::kOk && d[l].nstep == next_sample[l];
        if (want[l]) next_sample[l] += runs_[run_of[l]].options.record_every;
        any_sample = any_sample || want[l];
      }
      const bool aux_ok = !any_sample || stepper.eval_aux(dp.data(), want.data());
      for (int l = 0; l < W; ++l) {
        if (!active[l]) continue;
        Data& dl = d[l];
        const RunOptions& o = runs_[run_of[l]].options;
        const std::int64_t s = dl.nstep;
        if (want[l]) {
          if (aux_ok) {
            take_sample(model_, dl, *sink[l]);
          } else {
            dl.status = Status::kEvalError;
            dl.fail_step = s;
          }
        }
        const bool cancelled = ((s + 1) & 63) == 0 && cancel_.load(std::memory_order_relaxed);
        if (dl.status != Status::kOk || s == o.nsteps || cancelled) finish(l);
      }
    }
  } catch (const std::exception& e) {
    fail_worker(e.what());
  } catch (...) {
    fail_worker("unknown error in a batch worker");
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (--active_ == 0) cv_.notify_all();
}

bool BatchJob::wait_for(double seconds) {
  std::unique_lock<std::mutex> lock(mu_);
  return cv_.wait_for(lock, std::chrono::duration<double>(seconds),
                      [this] { return active_ == 0; });
}

void BatchJob::wait() {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait(lock, [this] { return active_ == 0; });
}

std::string BatchJob::error() {
  std::lock_guard<std::mutex> lock(mu_);
  return error_;
}

}  // namespace smic
