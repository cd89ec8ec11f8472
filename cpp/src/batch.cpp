// smic: batch runner on the persistent pool (see batch.hpp).
#include "smic/batch.hpp"

#include <chrono>
#include <algorithm>
#include <exception>
#include <limits>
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

void BatchJob::start(int threads) {
  if (started_) throw std::logic_error("BatchJob.start: already started");
  if (threads < 1) throw std::invalid_argument("threads must be >= 1");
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

void BatchJob::work() {
  try {
    Data d = make_data(model_);  // one Data per worker, reused for all its runs
    OnlineMetrics om(channels_, model_.nx);
    for (;;) {
      if (cancel_.load(std::memory_order_relaxed)) break;
      const std::size_t i = next_.fetch_add(1, std::memory_order_relaxed);
      if (i >= runs_.size()) break;
      run_one(i, d, om);
      done_.fetch_add(1, std::memory_order_relaxed);
    }
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(mu_);
    if (error_.empty()) error_ = e.what();
    cancel_.store(true);
  } catch (...) {
    std::lock_guard<std::mutex> lock(mu_);
    if (error_.empty()) error_ = "unknown error in a batch worker";
    cancel_.store(true);
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (--active_ == 0) cv_.notify_all();
}

void BatchJob::run_one(std::size_t i, Data& d, OnlineMetrics& om) {
  const RunConfig& rc = runs_[i];
  RunOutput& o = out_[i];
  const RunOptions& opts = rc.options;
  configure(model_, opts, d);
  reset(model_, d, opts.x0.data());
  om.reset(rc.metric);
  if (traj_every_ > 0) {
    const std::int64_t rows = record_rows(opts.nsteps, opts.record_every) / traj_every_ + 1;
    o.traj_t.reserve(rows);
    o.traj.reserve(rows * model_.nchan());
  }
  BatchSink sink(model_, om, o, traj_every_);
  run(model_, d, opts.nsteps, opts.record_every, sink, &cancel_);
  const bool complete = d.status == Status::kOk && d.nstep == opts.nsteps;
  o.status = d.status != Status::kOk ? d.status : (complete ? Status::kOk : Status::kCancelled);
  o.nstep = d.nstep;
  o.fail_step = d.fail_step;
  o.fail_time = d.fail_time;
  o.fail_index = d.fail_index;
  o.fail_value = d.fail_value;
  om.finish(complete, o.metrics.data());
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
