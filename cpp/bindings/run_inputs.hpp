// smic bindings: THE translation of one run's input arrays into a Data (single runs and
// batches both use it, so a run of a batch gets exactly the inputs of the single run).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "smic/data.hpp"
#include "smic/model.hpp"

namespace smic_py {

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// The inputs of one run, as `smic.simulate.RunInputs.core_kwargs()` names them.
struct RunArrays {
  Array p, pm, pc, pe, ref_x0, ref_v0, blends, F_d, road_amp, x0, u_fixed;
  int road_kind = 0;
  double road_t0 = 0.0, road_freq = 0.0, dt = 0.0;
  std::int64_t nsteps = 0;
  int record_every = 1, integrator = 0, plant = 0, control = 0, hold_every = 1;
  double state_bound = 1e6;
  bool nominal = false;
  double min_dls_ratio = 0.0;  // ill-conditioned task Jacobian check (0: off)
};

/// Where the recorder finds the DLS check's inputs: the aux index of `jac.sigma_min` and the
/// offset of `k_m` in pc, from the model's manifest (the one source of channel names and
/// layouts); -1 where the model has none (a model generated before the channel existed).
struct DlsIndices {
  int sigma = -1;
  int k_m = -1;
};

/// Parsed once per model.  Callers hold the GIL (it guards the cache and runs json.loads).
inline DlsIndices dls_indices(const smic::Model& model) {
  struct Entry {
    std::string manifest;  // a model registered later at the same address is not mistaken
    DlsIndices idx;
  };
  static std::map<const smic::Model*, Entry> cache;
  auto it = cache.find(&model);
  if (it != cache.end() && it->second.manifest == model.manifest) return it->second.idx;
  DlsIndices idx;
  py::dict mf = py::module_::import("json").attr("loads")(model.manifest);
  py::list aux = mf["channels"]["aux"];
  for (py::ssize_t i = 0; i < static_cast<py::ssize_t>(aux.size()); ++i)
    if (aux[i].cast<std::string>() == "jac.sigma_min") idx.sigma = static_cast<int>(i);
  for (auto e : mf["layouts"]["pc"]["entries"])
    if (e["name"].cast<std::string>() == "k_m") idx.k_m = e["offset"].cast<int>();
  cache[&model] = Entry{model.manifest, idx};
  return idx;
}

inline std::vector<double> as_vector(const Array& a, const char* field, py::ssize_t want) {
  if (a.ndim() != 1 || a.size() != want)
    throw py::value_error(std::string(field) + ": expected a 1-D array of " +
                          std::to_string(want) + " values, got " + std::to_string(a.size()) +
                          " values in " + std::to_string(a.ndim()) + " dimension(s)");
  return std::vector<double>(a.data(), a.data() + a.size());
}

/// Validate the arrays and build the run's Data; `x0` receives the initial [q, v].
/// @throws py::value_error naming the field, the value and what is allowed.
inline smic::Data make_run_data(const smic::Model& model, const RunArrays& in,
                                std::vector<double>& x0) {
  smic::Data d = smic::make_data(model);
  d.p = as_vector(in.p, "p", model.np);
  d.pm = as_vector(in.pm, "pm", model.np);
  d.pc = as_vector(in.pc, "pc", model.npc);
  d.pe = as_vector(in.pe, "pe", model.npe);
  d.ref_x0 = as_vector(in.ref_x0, "ref_x0", model.m);
  d.ref_v0 = as_vector(in.ref_v0, "ref_v0", model.m);
  d.F_d = as_vector(in.F_d, "F_d", model.m);
  d.road_amp = as_vector(in.road_amp, "road_amp", model.ny);
  d.u_fixed = as_vector(in.u_fixed, "u_fixed", model.nslow);
  const Array& blends = in.blends;
  if (blends.size() > 0) {
    if (blends.ndim() != 2 || (blends.shape(1) != 4 && blends.shape(1) != 5))
      throw py::value_error("blends: expected shape (nblend, 4 or 5) [row, t0, dv, T, kind]");
    auto b = blends.unchecked<2>();
    const bool has_kind = blends.shape(1) == 5;
    for (py::ssize_t i = 0; i < blends.shape(0); ++i) {
      // check before converting: a NaN or huge double cast to int is undefined behaviour
      const double row = b(i, 0), kind = has_kind ? b(i, 4) : 0.0;
      if (!(row >= 0 && row < model.m && row == std::floor(row))) {
        const bool whole = std::isfinite(row) && std::abs(row) < 1e15 && row == std::floor(row);
        const std::string rs = whole ? std::to_string(static_cast<long long>(row))
                                     : std::to_string(row);
        throw py::value_error("blends[" + std::to_string(i) + "]: Blend.row " + rs +
                              " outside [0, " + std::to_string(model.m) + ") (an integer)");
      }
      if (!(kind == 0.0 || kind == 1.0))
        throw py::value_error("blends[" + std::to_string(i) + "]: Blend.kind must be 0 " +
                              "(velocity) or 1 (position)");
      d.blends.push_back({static_cast<int>(row), b(i, 1), b(i, 2), b(i, 3),
                          static_cast<int>(kind)});
    }
  }
  if (in.road_kind < 0 || in.road_kind > 2) throw py::value_error("road_kind must be 0, 1 or 2");
  if (in.integrator < 0 || in.integrator > 2)
    throw py::value_error("integrator must be 0, 1 or 2");
  if (in.plant < 0 || in.plant > 1) throw py::value_error("plant must be 0 or 1");
  if (in.control < 0 || in.control > 2) throw py::value_error("control must be 0, 1 or 2");
  if (in.nsteps < 0) throw py::value_error("nsteps must be >= 0");
  if (in.record_every < 1) throw py::value_error("record_every must be >= 1");
  d.road_kind = static_cast<smic::RoadKind>(in.road_kind);
  d.road_t0 = in.road_t0;
  d.road_freq = in.road_freq;
  d.dt = in.dt;
  d.integrator = static_cast<smic::Integrator>(in.integrator);
  d.plant = static_cast<smic::PlantVariant>(in.plant);
  d.control = static_cast<smic::ControlMode>(in.control);
  d.hold_every = in.hold_every;
  d.state_bound = in.state_bound;
  d.nominal = in.nominal;
  if (!(in.min_dls_ratio >= 0.0 && in.min_dls_ratio < 1.0))  // also rejects NaN
    throw py::value_error("min_dls_ratio must be in [0, 1) (0: off), got " +
                          std::to_string(in.min_dls_ratio));
  d.min_dls_ratio = in.min_dls_ratio;
  if (in.min_dls_ratio > 0.0) {
    const DlsIndices idx = dls_indices(model);
    if (idx.sigma < 0 || idx.k_m < 0)
      throw py::value_error("min_dls_ratio = " + std::to_string(in.min_dls_ratio) +
                            ": model " + model.name + " has no aux channel jac.sigma_min or " +
                            "no k_m in pc (generated by an older smic_codegen); use 0 (off)");
    d.dls_sigma = idx.sigma;
    d.dls_k_m = idx.k_m;
  }
  smic::check(model, d);
  x0 = as_vector(in.x0, "x0", model.nq + model.nv);
  return d;
}

}  // namespace smic_py
