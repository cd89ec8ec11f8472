// smic: pybind11 bindings of the batch runner (`smic._core.BatchJob`).
//
// The calling thread never blocks with the GIL held: `wait` sleeps in C++ with the GIL
// released in short slices, and between slices takes the GIL to run PyErr_CheckSignals (Ctrl-C)
// and the progress callback.  Workers never touch Python objects.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "smic/run_options.hpp"
#include "smic/batch.hpp"
#include "smic/data.hpp"
#include "smic/model.hpp"
#include "smic/online_metrics.hpp"

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {


// Per-run metric constants (smic.analysis.MetricParams as a dict) -> MetricParams; t_end is
// set by BatchJob::add from the run's length.  Unknown keys are an error.
smic::MetricParams metric_params(const py::dict& metric) {
  smic::MetricParams mp;
  const std::pair<const char*, double*> scalars[] = {
      {"F_d", &mp.F_d}, {"tail", &mp.tail}, {"force_band", &mp.force_band},
      {"contact_grace", &mp.contact_grace}, {"sample_spacing", &mp.sample_spacing},
      {"tol", &mp.tol}};
  std::string known = "deflection_band";
  for (const auto& [key, dst] : scalars) known += std::string(", ") + key;
  for (auto item : metric) {
    const std::string k = py::str(item.first);
    bool found = k == "deflection_band";
    for (const auto& [key, dst] : scalars) found = found || k == key;
    if (!found)
      throw py::value_error("BatchJob.add: unknown metric parameter '" + k + "'; known: " +
                            known);
  }
  for (const auto& [key, dst] : scalars)
    if (metric.contains(key)) *dst = metric[key].cast<double>();
  if (metric.contains("deflection_band"))
    mp.deflection_band = metric["deflection_band"].cast<std::vector<double>>();
  return mp;
}

// A batch run: the options exactly as _core.simulate takes them, and the metric constants.
smic::RunConfig run_config(const smic::RunOptions& options, const py::dict& metric) {
  smic::RunConfig rc;
  rc.options = options;
  rc.metric = metric_params(metric);
  return rc;
}

// The metric channel lists (smic.analysis.metric_channel_indices) -> MetricChannels.
smic::MetricChannels channels_from(const py::dict& ch) {
  smic::MetricChannels c;
  const std::pair<const char*, std::vector<int>*> lists[] = {
      {"error", &c.error}, {"flexible", &c.flexible}, {"quasi_static", &c.quasi_static},
      {"input", &c.input}, {"sliding", &c.sliding}};
  std::string known = "force";
  for (const auto& [key, dst] : lists) known += std::string(", ") + key;
  for (auto item : ch) {
    const std::string k = py::str(item.first);
    bool found = k == "force";
    for (const auto& [key, dst] : lists) found = found || k == key;
    if (!found) throw py::value_error("metric channels: unknown key '" + k + "'; known: " + known);
  }
  if (ch.contains("force")) c.force = ch["force"].cast<int>();
  for (const auto& [key, dst] : lists)
    if (ch.contains(key)) *dst = ch[key].cast<std::vector<int>>();
  return c;
}

// Wait for the job, polling Ctrl-C and the progress callback every `poll` seconds.  On a
// signal: cancel, wait for the workers (they stop within 64 steps), re-raise.  Returns true
// when the job has finished, false if `timeout` (< 0: none) elapsed first.
bool wait(smic::BatchJob& job, double timeout, double poll, const py::object& progress) {
  if (!job.started()) throw py::value_error("BatchJob.wait: call start() first");
  double waited = 0.0;
  for (;;) {
    const double slice = timeout >= 0 ? std::min(poll, timeout - waited) : poll;
    bool finished;
    {
      py::gil_scoped_release no_gil;
      finished = job.wait_for(slice > 0 ? slice : 0.0);
    }
    waited += slice;
    if (PyErr_CheckSignals() != 0) {
      job.cancel();
      {
        py::gil_scoped_release no_gil;
        job.wait();
      }
      throw py::error_already_set();
    }
    if (!progress.is_none()) {
      try {
        progress(job.done());
      } catch (...) {
        job.cancel();
        py::gil_scoped_release no_gil;
        job.wait();
        throw;
      }
    }
    if (finished) {
      const std::string err = job.error();
      if (!err.empty()) throw std::runtime_error("batch worker failed: " + err);
      return true;
    }
    if (timeout >= 0 && waited >= timeout) return false;
  }
}

py::dict results(smic::BatchJob& job) {
  if (job.started() && !job.wait_for(0.0))
    throw std::runtime_error("BatchJob.results: the job is still running; wait() first");
  const auto& out = job.outputs();
  const py::ssize_t n = static_cast<py::ssize_t>(out.size());
  py::array_t<int> status(n), fail_index(n);
  py::array_t<std::int64_t> nstep(n), fail_step(n);
  Array fail_time(n), fail_value(n);
  const py::ssize_t nm = static_cast<py::ssize_t>(job.channels().size());
  Array metrics({n, nm});
  auto st = status.mutable_unchecked<1>();
  auto fi = fail_index.mutable_unchecked<1>();
  auto ns = nstep.mutable_unchecked<1>();
  auto fs = fail_step.mutable_unchecked<1>();
  auto ft = fail_time.mutable_unchecked<1>();
  auto fv = fail_value.mutable_unchecked<1>();
  auto mt = metrics.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const smic::RunOutput& o = out[i];
    st(i) = static_cast<int>(o.status);  // an int column (Status values) for the tables
    fi(i) = o.fail_index;
    ns(i) = o.nstep;
    fs(i) = o.fail_step;
    ft(i) = o.fail_time;
    fv(i) = o.fail_value;
    for (py::ssize_t k = 0; k < nm; ++k) mt(i, k) = o.metrics[k];
  }
  py::dict r;
  r["status"] = status;
  r["nstep"] = nstep;
  r["fail_step"] = fail_step;
  r["fail_time"] = fail_time;
  r["fail_index"] = fail_index;
  r["fail_value"] = fail_value;
  r["metrics"] = metrics;
  return r;
}

// Trajectory of run i as the arrays of _core.simulate (time (nt,), data (nt, nchan)).
py::dict trajectory(smic::BatchJob& job, py::ssize_t i) {
  if (job.started() && !job.wait_for(0.0))
    throw std::runtime_error("BatchJob.trajectory: the job is still running; wait() first");
  auto& out = job.outputs();
  if (i < 0 || i >= static_cast<py::ssize_t>(out.size()))
    throw py::index_error("run index " + std::to_string(i) + " outside [0, " +
                          std::to_string(out.size()) + ")");
  const smic::RunOutput& o = out[i];
  const py::ssize_t nt = static_cast<py::ssize_t>(o.traj_t.size());
  const py::ssize_t nc = job.model().nchan();
  py::dict r;
  r["time"] = Array(nt, o.traj_t.data());
  r["data"] = Array({nt, nc}, o.traj.data());
  return r;
}

}  // namespace

void bind_batch(py::module_& m) {
  // (name, role, needs_end) of every metric kind in output order (smic.analysis checks its table)
  static const char* const roles[] = {"run", "task_row", "flexible", "actuated"};
  auto kinds = py::list();
  for (int i = 0; i < smic::kNumMetricKinds; ++i) {
    const smic::MetricKindInfo& k = smic::metric_kinds()[i];
    kinds.append(py::make_tuple(k.name, roles[static_cast<int>(k.role)], k.needs_end));
  }
  m.attr("METRIC_KINDS") = py::tuple(kinds);
  py::class_<smic::BatchJob>(m, "BatchJob",
                             "Runs on the persistent C++ thread pool with online metrics.")
      .def(py::init([](const smic::Model& model, const py::dict& channels, int traj_every) {
             return std::make_unique<smic::BatchJob>(model, channels_from(channels),
                                                     traj_every);
           }),
           py::arg("model"), py::arg("channels"), py::arg("traj_every") = 0,
           py::keep_alive<1, 2>(),
           "channels: {force, error, flexible, quasi_static, input, sliding} indices into "
           "[state, aux] (smic.analysis.metric_channel_indices); "
           "traj_every: 0 = no trajectories, n = keep every n-th sample")
      .def(
          "add",
          [](smic::BatchJob& job, const smic::RunOptions& run, const py::dict& metric) {
            try {
              smic::RunConfig rc = run_config(run, metric);
              if (rc.metric.deflection_band.size() != job.channels().flexible.size())
                throw py::value_error(
                    "BatchJob.add: metric deflection_band has " +
                    std::to_string(rc.metric.deflection_band.size()) +
                    " entries, the metric channels name " +
                    std::to_string(job.channels().flexible.size()) + " flexible coordinates");
              job.add(std::move(rc));
            } catch (const std::invalid_argument& e) {
              throw py::value_error(e.what());
            }
            return job.size() - 1;
          },
          py::arg("run"), py::arg("metric"),
          "Append a run: `run` = its RunOptions (validated against the model), `metric` = "
          "per-run metric constants.")
      .def(
          "start",
          [](smic::BatchJob& job, int threads, int lanes) {
            try {
              job.start(threads, lanes);
            } catch (const std::invalid_argument& e) {
              throw py::value_error(e.what());
            }
          },
          py::arg("threads"), py::arg("lanes") = 1,
          "Submit the runs to the pool; returns immediately.  `lanes` >= 2: runs in lockstep "
          "through the lane form of that width; 0: the model's widest the CPU runs natively, else "
          "1; 1: one run at a time.")
      .def_property_readonly("lanes", &smic::BatchJob::lanes)
      .def("wait", &wait, py::arg("timeout") = -1.0, py::arg("poll") = 0.05,
           py::arg("progress") = py::none(),
           "Wait (GIL released) for the job; Ctrl-C cancels it and raises KeyboardInterrupt. "
           "progress(done) is called every `poll` seconds. Returns False on timeout.")
      .def("cancel", &smic::BatchJob::cancel, "Stop the job (runs end within 64 steps).")
      .def(
          "join",
          [](smic::BatchJob& job) {
            py::gil_scoped_release no_gil;
            job.wait();
          },
          "Wait for the workers without polling signals (after cancel()).")
      .def_property_readonly("done", &smic::BatchJob::done)
      .def_property_readonly("size", &smic::BatchJob::size)
      .def_property_readonly("started", &smic::BatchJob::started)
      .def("results", &results, "Per-run status, failure data and metrics (n, nmetrics).")
      .def("trajectory", &trajectory, py::arg("i"),
           "Recorded samples of run i: {'time': (nt,), 'data': (nt, nchan)}.");
}
