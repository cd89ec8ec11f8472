// smic benchmarks: the scenario fixture written by bench/python/smic_bench/fixture.py.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "smic/data.hpp"
#include "smic/model.hpp"

namespace smic_bench {

/// The records of a fixture file: `model`, `hash`, the scenario's run options (records
/// `run.<field>`, the text serialisation of smic::RunOptions) and named vectors `fn.*`
/// (see fixture.py).
struct Fixture {
  std::string model;   // registry name of the model
  std::string hash;    // content hash of the generated code the fixture was written with
  smic::RunOptions options;  // the scenario exactly as smic.prepare made it
  std::map<std::string, std::vector<double>> v;  // key -> values (function inputs)

  /// Values of `key`; throws std::runtime_error naming the key if it is missing or, when
  /// `n >= 0`, has another size.
  const std::vector<double>& get(const std::string& key, int n = -1) const;
  /// Scalar record `key`.
  double scalar(const std::string& key) const { return get(key, 1)[0]; }
};

/// Read a fixture file; throws std::runtime_error with the file name and line on bad input.
Fixture load_fixture(const std::string& path);

/// The content hash compiled into `model` (from its manifest), or "" if none is found.
std::string model_hash(const smic::Model& model);

/// A Data for the fixture's scenario, made from its RunOptions as the Python binding makes
/// it (smic::make_run_data) and reset to the initial state (t = 0).
smic::Data make_scenario_data(const smic::Model& model, const Fixture& fx);

}  // namespace smic_bench
