// smic benchmarks: fixture reader and the scenario Data.
#include "fixture.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "smic/step.hpp"

namespace smic_bench {

const std::vector<double>& Fixture::get(const std::string& key, int n) const {
  auto it = v.find(key);
  if (it == v.end()) throw std::runtime_error("fixture: no record '" + key + "'");
  if (n >= 0 && static_cast<int>(it->second.size()) != n)
    throw std::runtime_error("fixture: record '" + key + "' has " +
                             std::to_string(it->second.size()) + " values, the model needs " +
                             std::to_string(n) + " (fixture written for another build?)");
  return it->second;
}

Fixture load_fixture(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("fixture: cannot open '" + path + "'");
  Fixture fx;
  std::string line, options;  // options: the run.* records, prefix stripped
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    if (line.rfind("run.", 0) == 0) {
      options += line.substr(4) + "\n";
      continue;
    }
    std::istringstream ss(line);
    std::string key;
    ss >> key;
    if (key == "model") {
      ss >> fx.model;
      continue;
    }
    if (key == "hash") {
      ss >> fx.hash;
      continue;
    }
    long n = -1;
    ss >> n;
    if (!ss || n < 0)
      throw std::runtime_error(path + ":" + std::to_string(lineno) + ": expected '<key> <n> values'");
    std::vector<double> vals(static_cast<std::size_t>(n));
    for (long i = 0; i < n; ++i) {
      // strtod, not operator>>: it reads "inf"/"nan" and every 17-digit value exactly
      std::string tok;
      if (!(ss >> tok))
        throw std::runtime_error(path + ":" + std::to_string(lineno) + ": record '" + key +
                                 "' has fewer than " + std::to_string(n) + " values");
      vals[static_cast<std::size_t>(i)] = std::strtod(tok.c_str(), nullptr);
    }
    fx.v[key] = std::move(vals);
  }
  if (fx.model.empty()) throw std::runtime_error("fixture '" + path + "': no 'model' record");
  if (options.empty()) throw std::runtime_error("fixture '" + path + "': no 'run.*' records");
  fx.options = smic::from_text(options, path + " (run.* records)");
  return fx;
}

std::string model_hash(const smic::Model& model) {
  const std::string key = "\"content_hash\": \"";
  const auto pos = model.manifest.find(key);
  if (pos == std::string::npos) return "";
  const auto start = pos + key.size();
  return model.manifest.substr(start, model.manifest.find('"', start) - start);
}

smic::Data make_scenario_data(const smic::Model& model, const Fixture& fx) {
  smic::Data d = smic::make_run_data(model, fx.options);
  smic::reset(model, d, d.x0.data());
  return d;
}

}  // namespace smic_bench
