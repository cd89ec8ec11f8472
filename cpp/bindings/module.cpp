// smic: pybind11 module `smic._core` (thin: sizes checked here, physics in the core).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "smic/data.hpp"
#include "smic/lanes.hpp"
#include "smic/model.hpp"
#include "smic/step.hpp"

namespace py = pybind11;

void bind_batch(py::module_& m);    // bind_batch.cpp: the batch runner (smic.sweep)
void bind_options(py::module_& m);  // bind_options.cpp: RunOptions and the enums
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {


// Evaluate generated function `fname` of `model` on dense inputs.  Outputs are returned as
// (rows, cols) C-ordered arrays (CasADi stores them column-major).
py::list eval_function(const smic::Model& model, const std::string& fname, py::list inputs) {
  const int fi = model.find(fname);
  if (fi < 0) {
    std::string valid;
    for (int i = 0; i < model.n_functions; ++i)
      valid += (i ? ", " : "") + std::string(model.functions[i].name);
    throw py::key_error("model " + model.name + " has no function '" + fname +
                        "'; available: " + valid);
  }
  const smic::FunctionEntry& f = model.functions[fi];
  if (static_cast<int>(inputs.size()) != f.n_in)
    throw py::value_error(fname + ": expected " + std::to_string(f.n_in) + " inputs, got " +
                          std::to_string(inputs.size()));
  std::vector<std::vector<double>> in(f.n_in);
  for (int i = 0; i < f.n_in; ++i) {
    Array a = inputs[i].cast<Array>();
    if (a.size() != f.in_sizes[i])
      throw py::value_error(fname + ": input " + std::to_string(i) + " must have " +
                            std::to_string(f.in_sizes[i]) + " values, got " +
                            std::to_string(a.size()));
    in[i].assign(a.data(), a.data() + a.size());
  }
  std::vector<std::vector<double>> out(f.n_out);
  std::vector<const double*> arg(std::max(model.sz_arg, f.n_in), nullptr);
  std::vector<double*> res(std::max(model.sz_res, f.n_out), nullptr);
  for (int i = 0; i < f.n_in; ++i) arg[i] = in[i].data();
  for (int i = 0; i < f.n_out; ++i) {
    out[i].assign(static_cast<std::size_t>(f.out_rows[i]) * f.out_cols[i], 0.0);
    res[i] = out[i].data();
  }
  std::vector<int> iw(std::max(model.sz_iw, 1));
  std::vector<double> w(std::max(model.sz_w, 1));
  if (f.eval(arg.data(), res.data(), iw.data(), w.data(), 0) != 0)
    throw std::runtime_error(fname + ": evaluation failed");
  py::list result;
  for (int i = 0; i < f.n_out; ++i) {
    const int r = f.out_rows[i], c = f.out_cols[i];
    Array a({r, c});
    auto v = a.mutable_unchecked<2>();
    for (int j = 0; j < c; ++j)
      for (int k = 0; k < r; ++k) v(k, j) = out[i][static_cast<std::size_t>(j) * r + k];
    result.append(a);
  }
  return result;
}

// Ctrl-C during one run, as BatchJob.wait polls it: `run` asks every 64 steps; at most every
// 20 ms this takes the GIL and runs Python's signal handlers (PyErr_CheckSignals).  An
// exception they raise (KeyboardInterrupt) stops the run and is kept for the caller, who hands
// it back with the trajectory so far.  Only on the main thread: Python runs signal handlers
// nowhere else, and other threads need not contend for the GIL.
class SignalPoll final : public smic::StopPoll {
 public:
  bool operator()() override {
    const auto now = std::chrono::steady_clock::now();
    if (now < next_) return false;
    next_ = now + kEvery;
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() == 0) return false;
    error_ = std::make_unique<py::error_already_set>();  // fetches (and clears) the exception
    return true;
  }
  // the exception a signal handler raised, or nullptr (call with the GIL)
  const py::error_already_set* error() const { return error_.get(); }

 private:
  static constexpr std::chrono::milliseconds kEvery{20};
  std::chrono::steady_clock::time_point next_ = std::chrono::steady_clock::now() + kEvery;
  std::unique_ptr<py::error_already_set> error_;
};

bool on_main_thread() {
  py::module_ threading = py::module_::import("threading");
  return threading.attr("current_thread")().is(threading.attr("main_thread")());
}

// Validate the options against the model (ValueError naming the field), run, and return the
// recorded arrays.  A signal handler's exception (Ctrl-C) ends the run early with status
// CANCELLED and is returned as "interrupt" (the key is there only then).
py::dict simulate(const smic::Model& model, const smic::RunOptions& options) {
  smic::Data d = smic::make_run_data(model, options);
  const std::int64_t nsteps = options.nsteps;
  const int record_every = options.record_every;
  const std::int64_t rows = smic::record_rows(nsteps, record_every);
  Array tout(rows);
  Array out({static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(model.nchan())});
  double* tp = tout.mutable_data();
  double* op = out.mutable_data();
  std::int64_t written = 0;
  std::optional<SignalPoll> poll;
  if (on_main_thread()) poll.emplace();
  {
    py::gil_scoped_release no_gil;
    smic::reset(model, d, d.x0.data());  // the Data's copy: no Python object without the GIL
    written = smic::simulate(model, d, nsteps, record_every, tp, op, rows,
                             poll ? &*poll : nullptr);
  }
  py::dict r;
  if (poll && poll->error()) {  // stopped by a signal: a status of its own, nothing failed
    d.status = smic::Status::kCancelled;
    d.fail_step = d.nstep;
    d.fail_time = d.t;
    r["interrupt"] = poll->error()->value();
  }
  r["time"] = tout[py::slice(0, written, 1)];
  r["data"] = out[py::slice(0, written, 1)];
  r["status"] = d.status;
  r["status_name"] = smic::to_string(d.status);
  r["fail_step"] = d.fail_step;
  r["fail_time"] = d.fail_time;
  r["fail_index"] = d.fail_index;
  r["fail_state"] = Array(model.nx, d.x.data());
  r["fail_value"] = d.fail_value;
  r["nstep"] = d.nstep;
  r["limit_index"] = d.limit_index;  // worst excess of a position/velocity limit (-1: none)
  r["limit_value"] = d.limit_value;
  r["limit_bound"] = d.limit_bound;
  r["limit_time"] = d.limit_time;
  r["limit_first_time"] = d.limit_first_time;
  r["limit_steps"] = d.limit_steps;
  return r;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  py::register_exception<smic::LibraryMismatch>(m, "LibraryMismatch", PyExc_RuntimeError);
  m.doc() = "smic compiled core: generated model functions and the closed-loop simulator";
  m.def("list_models", &smic::list_models,
        "Names of the registered models: the built-ins, then runtime models in load order.");
  m.def("is_builtin_model", &smic::is_builtin_model, py::arg("name"));
  m.def("native_lane_width", &smic::native_lane_width,
        "The widest lanes this CPU runs natively: 8 with AVX-512F, 4 with AVX2, else 2.");
  m.def("isa_tier", &smic::isa_tier,
        "The highest instruction-set tier of the stage functions this process calls: the "
        "CPU's ('baseline', 'x86-64-v3' or 'x86-64-v4'), capped by the environment variable "
        "SMIC_ISA (ValueError if it names no tier).");
  m.def("auto_lane_width", &smic::auto_lane_width, py::arg("model"),
        "smic.sweep(lanes='auto'): the model's widest lane form the CPU runs natively, else 1.");
  m.attr("MODEL_ABI_VERSION") = SMIC_MODEL_ABI_VERSION;
  {  // provenance: how this core and the built-in models' generated C were compiled
    py::dict info;
    info["build_type"] = SMIC_BUILD_TYPE;
    info["cxx_compiler"] = SMIC_CXX_COMPILER;
    info["cxx_flags"] = SMIC_CXX_FLAGS;
    info["c_compiler"] = SMIC_C_COMPILER;
    info["c_flags"] = SMIC_C_FLAGS;
    m.attr("BUILD_INFO") = info;
  }
  py::class_<smic::Model>(m, "Model", "A registered model (immutable, shared).")
      .def_readonly("name", &smic::Model::name)
      .def_readonly("library", &smic::Model::library,
                    "shared library of a runtime model ('' for a built-in)")
      .def_readonly("manifest", &smic::Model::manifest, "JSON manifest text")
      .def_readonly("nq", &smic::Model::nq)
      .def_readonly("nv", &smic::Model::nv)
      .def_readonly("ny", &smic::Model::ny)
      .def_readonly("nslow", &smic::Model::nslow)
      .def_readonly("m", &smic::Model::m)
      .def_readonly("nx", &smic::Model::nx)
      .def_property_readonly("lane_widths", &smic::lane_widths,
                             "widths of the lane forms the model carries that this CPU runs "
                             "(each is compiled for its instruction set; empty: none)")
      .def_readonly("isa", &smic::Model::isa,
                    "instruction-set tier its stage functions run (smic_codegen.sources "
                    "ISA_TIERS, or 'baseline')")
      .def_readonly("naux", &smic::Model::naux)
      .def_readonly("np", &smic::Model::np)
      .def_readonly("npc", &smic::Model::npc)
      .def_readonly("npe", &smic::Model::npe)
      // offsets from the model entry (ABI v2, written by the generator; -1: absent)
      .def_readonly("aux_u", &smic::Model::aux_u, "aux index of the first input channel")
      .def_readonly("aux_contact", &smic::Model::aux_contact, "aux index of the contact force")
      .def_readonly("aux_sigma_min", &smic::Model::aux_sigma_min, "aux index of jac.sigma_min")
      .def_readonly("pc_k_m", &smic::Model::pc_k_m, "offset of k_m in pc")
      .def_property_readonly("nchan", &smic::Model::nchan)
      .def_property_readonly("functions",
                             [](const smic::Model& md) {
                               std::vector<std::string> v;
                               for (int i = 0; i < md.n_functions; ++i)
                                 v.emplace_back(md.functions[i].name);
                               return v;
                             })
      .def("eval", &eval_function, py::arg("name"), py::arg("inputs"),
           "Evaluate a generated function on dense inputs; returns a list of 2-D arrays.");
  m.def(
      "get_model", [](const std::string& name) -> const smic::Model& {
        try {
          return smic::get_model(name);
        } catch (const std::invalid_argument& e) {
          throw py::key_error(e.what());
        }
      },
      py::return_value_policy::reference, py::arg("name"));
  m.def(
      "load_model_library",
      [](const std::string& path, const std::string& expected_name,
         const std::string& expected_key) -> const smic::Model& {
        try {
          return smic::load_model_library(path, expected_name, expected_key);
        } catch (const std::invalid_argument& e) {
          throw py::value_error(e.what());
        }
      },
      py::return_value_policy::reference, py::arg("path"), py::arg("expected_name") = "",
      py::arg("expected_key") = "",
      "Load a model library written by smic.compile_model; returns its registered model. "
      "LibraryMismatch if it is not the model expected_name or the build expected_key.");
  bind_options(m);
  m.def(
      "stage_functions",
      [](const smic::RunOptions& o) {
        const std::string stage = smic::kStageFunctions[smic::stage_variant(o.plant, o.nominal)];
        return std::vector<std::string>{stage, stage + "_aux"};
      },
      py::arg("options"),
      "Names of the closed-loop functions a run with RunOptions `options` calls (stage "
      "function and its recording twin); smic.compile builds them if the library lacks them.");
  m.def(
      "stage_function",
      [](const smic::Model& model, const smic::RunOptions& options) {
        smic::Data d = smic::make_run_data(model, options);
        return std::string(model.functions[smic::stage_function(model, d)].name);
      },
      py::arg("model"), py::arg("options"),
      "Name of the generated function a run of these options calls at every stage: the "
      "first build-time specialisation of its variant whose assumptions hold for pc (same "
      "values bit for bit), else the general one (cl_rhs, cl_rhs_rigid, cl_rhs_nominal).");
  m.def("simulate", &simulate, py::arg("model"), py::arg("options"),
        "Run one closed-loop simulation of RunOptions `options` (GIL released); returns a dict "
        "of arrays and the Status.  On the main thread Ctrl-C is polled every 20 ms: the run "
        "stops with Status CANCELLED and the KeyboardInterrupt in 'interrupt'.");
  bind_batch(m);
}
