// smic: batch runner — many independent runs on the persistent thread pool, one Data per
// worker, metrics online (O(1) memory per run), trajectories only on request.
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "smic/data.hpp"
#include "smic/lanes.hpp"
#include "smic/model.hpp"
#include "smic/online_metrics.hpp"
#include "smic/step.hpp"
#include "smic/thread_pool.hpp"

namespace smic {

/// Everything one run of a batch needs: its options (validated by `BatchJob::add`, copied
/// into a worker's Data by `configure`) and the per-run constants of the metrics.
struct RunConfig {
  RunOptions options;
  MetricParams metric;
};

/// Outcome of one run of a batch.
struct RunOutput {
  Status status = Status::kCancelled;  ///< kCancelled also for a run that never started
  std::int64_t nstep = 0;         ///< steps taken
  std::int64_t fail_step = -1;    ///< step of the failure, -1 if none
  double fail_time = 0.0;         ///< time of the failed state [s]
  int fail_index = -1;            ///< failed state component, -1 if none
  double fail_value = 0.0;        ///< its value
  std::vector<double> metrics;    ///< MetricChannels::size() values, see `MetricKind`
  std::vector<double> traj_t;     ///< trajectory times (empty unless requested)
  std::vector<double> traj;       ///< trajectory rows [x, aux], row-major
};

/// One batch: a list of runs executed by `threads` worker tasks on the pool.  Workers take
/// the next run index from an atomic counter, so the assignment of runs to threads varies but
/// every run is computed alone on a freshly configured Data: results do not depend on the
/// thread count, the scheduling or the chunking.
class BatchJob {
 public:
  /// `traj_every` = 0: no trajectories; n >= 1: keep every n-th sample of each run.
  BatchJob(const Model& model, MetricChannels channels, int traj_every);
  ~BatchJob();  // cancels and waits for the workers
  BatchJob(const BatchJob&) = delete;
  BatchJob& operator=(const BatchJob&) = delete;

  /// Append a run (before `start`).  Throws std::invalid_argument for a bad configuration.
  void add(RunConfig run);
  std::size_t size() const { return runs_.size(); }

  /// Submit `threads` worker tasks to the process-wide pool (grown as needed); returns at once.
  /// `lanes` >= 2: each worker advances that many runs in lockstep through the model's lane
  /// form (lanes.hpp; a lane whose run ends takes the next run of the queue); 1: one run at a
  /// time; 0: `auto_lane_width(model)`.  Results do not depend on it.
  /// @throws std::invalid_argument for a width the model has no lane form of.
  void start(int threads, int lanes = 1);
  /// Lane width the job runs with (after `start`).
  int lanes() const { return lanes_; }
  /// Wait up to `seconds` for every worker to finish; true if they have.
  bool wait_for(double seconds);
  /// Wait until every worker has finished.
  void wait();
  /// Ask the workers to stop: the runs in progress stop within 64 steps, the others do not
  /// start; their status is Status::kCancelled.
  void cancel() { cancel_.store(true, std::memory_order_relaxed); }
  bool cancelled() const { return cancel_.load(std::memory_order_relaxed); }
  /// Runs finished so far (any status).
  std::size_t done() const { return done_.load(std::memory_order_relaxed); }
  bool started() const { return started_; }
  /// First error raised inside a worker (empty if none).
  std::string error();

  const std::vector<RunOutput>& outputs() const { return out_; }
  std::vector<RunOutput>& outputs() { return out_; }
  const Model& model() const { return model_; }
  const MetricChannels& channels() const { return channels_; }

 private:
  void work();  // one worker task: runs until no run is left or cancelled
  void run_one(std::size_t i, Data& d, OnlineMetrics& om);
  void work_lanes();  // one worker task with lanes_ lanes
  // configure run i into d (state reset, metrics reset, trajectory reserved)
  void begin_run(std::size_t i, Data& d, OnlineMetrics& om);
  // write run i's outcome from d and om
  void end_run(std::size_t i, const Data& d, OnlineMetrics& om);
  int lane_key(std::size_t i) const;  // runs of one key may share lanes (integrator, variant)
  void fail_worker(const char* what);  // record a worker's error and cancel the job

  const Model& model_;
  MetricChannels channels_;
  int traj_every_;
  int lanes_ = 1;
  std::vector<RunConfig> runs_;
  std::vector<std::size_t> order_;  // the queue: run indices, grouped by lane_key with lanes
  std::vector<RunOutput> out_;
  std::atomic<std::size_t> next_{0}, done_{0};
  std::atomic<bool> cancel_{false};
  bool started_ = false;
  int active_ = 0;  // worker tasks not yet finished (guarded by mu_)
  std::mutex mu_;
  std::condition_variable cv_;
  std::string error_;
};

}  // namespace smic
