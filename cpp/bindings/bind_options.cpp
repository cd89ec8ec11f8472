// smic: pybind11 bindings of the run contract -- `smic._core.RunOptions` (one property per
// field of smic::for_each_field, nothing listed here) and the enums, bound by name.
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <string>
#include <type_traits>
#include <vector>

#include "smic/data.hpp"
#include "smic/run_options.hpp"

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {

// a read-only copy: writing into it would silently change nothing, so numpy refuses instead
py::array readonly(Array a) {
  a.attr("setflags")(py::arg("write") = false);
  return std::move(a);
}

std::vector<double> vector_from(const char* field, const Array& a) {
  if (a.ndim() != 1)
    throw py::value_error(std::string("RunOptions.") + field + ": expected a 1-D array, got " +
                          std::to_string(a.ndim()) + " dimension(s)");
  return std::vector<double>(a.data(), a.data() + a.size());
}

// (nblend, 4 or 5) [row, t0, dv, T, kind]; row and kind must be integers (a NaN or huge double
// cast to int is undefined behaviour); the row range is checked against the model in validate
std::vector<smic::Blend> blends_from(const Array& a) {
  std::vector<smic::Blend> out;
  if (a.size() == 0) return out;
  if (a.ndim() != 2 || (a.shape(1) != 4 && a.shape(1) != 5))
    throw py::value_error("RunOptions.blends: expected shape (nblend, 4 or 5) "
                          "[row, t0, dv, T, kind]");
  auto b = a.unchecked<2>();
  const bool has_kind = a.shape(1) == 5;
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    const double row = b(i, 0), kind = has_kind ? b(i, 4) : 0.0;
    for (auto [what, v] : {std::pair<const char*, double>{"row", row}, {"kind", kind}})
      if (!(std::abs(v) < 1e9 && v == std::floor(v)))
        throw py::value_error("RunOptions.blends[" + std::to_string(i) + "]." + what + " = " +
                              py::repr(py::float_(v)).cast<std::string>() +
                              ": must be an integer");
    out.push_back({static_cast<int>(row), b(i, 1), b(i, 2), b(i, 3), static_cast<int>(kind)});
  }
  return out;
}

py::array blends_to(const std::vector<smic::Blend>& v) {
  Array a({static_cast<py::ssize_t>(v.size()), py::ssize_t{5}});
  auto m = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < v.size(); ++i) {
    const smic::Blend& b = v[i];
    const double row[5] = {static_cast<double>(b.row), b.t0, b.dv, b.T,
                           static_cast<double>(b.kind)};
    for (int j = 0; j < 5; ++j) m(i, j) = row[j];
  }
  return readonly(a);
}

std::string field_doc(const char* doc, smic::FieldSize size) {
  return size == smic::FieldSize::kScalar || size == smic::FieldSize::kAny
             ? std::string(doc)
             : std::string(doc) + "; a read-only float64 copy, assign a new array to change it";
}

}  // namespace

void bind_options(py::module_& m) {
  using smic::Status;
  py::native_enum<Status>(m, "Status", "enum.IntEnum",
                          "Outcome of a run (the int values are stable: batch tables).")
      .value("OK", Status::kOk)
      .value("NON_FINITE", Status::kNonFinite)
      .value("STATE_BOUND", Status::kStateBound)
      .value("EVAL_ERROR", Status::kEvalError)
      .value("ILL_CONDITIONED", Status::kIllConditioned)
      .value("INIT_ERROR", Status::kInitError)
      .value("LIMIT_EXCEEDED", Status::kLimitExceeded)
      .value("CANCELLED", Status::kCancelled)
      .finalize();
  m.def("status_text", [](Status s) { return std::string(smic::to_string(s)); },
        py::arg("status"), "Human-readable description of a Status ('state bound exceeded').");
  py::native_enum<smic::Integrator>(m, "Integrator", "enum.IntEnum", "Fixed-step scheme.")
      .value("RK4", smic::Integrator::kRK4)
      .value("HEUN", smic::Integrator::kHeun)
      .value("SEMI_IMPLICIT_EULER", smic::Integrator::kSemiImplicitEuler)
      .finalize();
  py::native_enum<smic::ControlMode>(m, "ControlMode", "enum.IntEnum",
                                     "How the applied torque is formed.")
      .value("CONTINUOUS", smic::ControlMode::kContinuous)
      .value("ZOH", smic::ControlMode::kZeroOrderHold)
      .value("FIXED", smic::ControlMode::kFixed)
      .finalize();
  py::native_enum<smic::PlantVariant>(m, "PlantVariant", "enum.IntEnum",
                                      "Which plant the closed loop integrates.")
      .value("FLEXIBLE", smic::PlantVariant::kFlexible)
      .value("RIGID", smic::PlantVariant::kRigid)
      .finalize();
  py::native_enum<smic::LimitMode>(m, "LimitMode", "enum.IntEnum",
                                   "What a run does outside its position/velocity limits.")
      .value("OFF", smic::LimitMode::kOff)
      .value("WARN", smic::LimitMode::kWarn)
      .value("STOP", smic::LimitMode::kStop)
      .finalize();
  py::native_enum<smic::RoadKind>(m, "RoadKind", "enum.IntEnum", "Road input profile u_r(t).")
      .value("NONE", smic::RoadKind::kNone)
      .value("STEP", smic::RoadKind::kStep)
      .value("SINE", smic::RoadKind::kSine)
      .finalize();

  using O = smic::RunOptions;
  py::class_<O> cls(m, "RunOptions",
                    "Every input of one run (smic/run_options.hpp): "
                    "RunOptions(**fields); validated against a model by simulate / BatchJob.add.");
  py::list names;
  smic::for_each_field([&](const char* name, auto member, smic::FieldSize size, const char* doc) {
    using T = std::decay_t<decltype(std::declval<O&>().*member)>;
    names.append(name);
    const std::string d = field_doc(doc, size);
    if constexpr (std::is_same_v<T, std::vector<double>>) {
      cls.def_property(
          name,
          [member](const O& o) {
            const std::vector<double>& v = o.*member;
            return readonly(Array(static_cast<py::ssize_t>(v.size()), v.data()));
          },
          [member, name](O& o, const Array& a) { o.*member = vector_from(name, a); }, d.c_str());
    } else if constexpr (std::is_same_v<T, std::vector<smic::Blend>>) {
      cls.def_property(
          name, [member](const O& o) { return blends_to(o.*member); },
          [member](O& o, const Array& a) { o.*member = blends_from(a); }, d.c_str());
    } else {
      cls.def_readwrite(name, member, d.c_str());
    }
  });
  const py::tuple fields(names);
  cls.attr("fields") = fields;
  cls.def(py::init([fields](const py::kwargs& kw) {
            py::object o = py::cast(O());
            for (auto item : kw) {
              if (!fields.contains(item.first))
                throw py::type_error("RunOptions: unknown field '" +
                                     py::str(item.first).cast<std::string>() + "'; fields: " +
                                     py::str(", ").attr("join")(fields).cast<std::string>());
              py::setattr(o, item.first, item.second);
            }
            return o.cast<O>();
          }),
          "RunOptions(**fields): defaults for the fields not given (vectors empty).")
      .def("copy", [](const O& o) { return O(o); }, "An independent copy.")
      .def("__copy__", [](const O& o) { return O(o); })
      .def("__deepcopy__", [](const O& o, const py::dict&) { return O(o); }, py::arg("memo"))
      .def("to_text", &smic::to_text,
           "Text serialisation, one record per field: 'name count v1 ... vcount' (exact).")
      .def_static("from_text", [](const std::string& text) { return smic::from_text(text); },
                  py::arg("text"), "Parse to_text() output.")
      .def("validate", &smic::validate, py::arg("model"),
           "Raise ValueError (naming the field, the value and what is allowed) unless these "
           "options fit `model`.")
      .def("__eq__", [](const O& a, const O& b) { return smic::to_text(a) == smic::to_text(b); })
      .def("__repr__",
           [](const O& o) {
             return "<RunOptions nsteps=" + std::to_string(o.nsteps) + " np=" +
                    std::to_string(o.p.size()) + " x0=" + std::to_string(o.x0.size()) + ">";
           })
      .def(py::pickle([](const O& o) { return smic::to_text(o); },
                      [](const std::string& text) { return smic::from_text(text); }));
}
