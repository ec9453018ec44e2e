// catchmap._core: the real-time core's Python binding (nanobind). Thin: each function
// checks its arrays' shapes and calls the core, which allocates nothing.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <cstdint>
#include <string>

#include "catchmap/flight.hpp"

namespace nb = nanobind;

namespace {

using Params = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Flags = nb::ndarray<const std::uint8_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Rows = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

void fly(Params x, int n, double dt, int turn, Flags on, Rows out) {
  const auto samples = static_cast<std::size_t>(n) + 1;
  if (n < 0 || x.shape(0) != catchmap::kFlightParams || on.shape(0) != samples ||
      out.shape(0) != samples || out.shape(1) != 9)
    throw nb::value_error(("fly: x needs " + std::to_string(catchmap::kFlightParams) +
                           " values, on n + 1 flags, out (n + 1, 9) rows")
                              .c_str());
  catchmap::fly(x.data(), n, dt, turn, on.data(), out.data());
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "catchmap's real-time core (C++), bound by nanobind";
  // Arrays are taken as they are (noconvert): a wrong dtype or layout is a TypeError, never
  // a silent copy that would leave the caller's `out` unwritten.
  m.def("fly", &fly, nb::arg("x").noconvert(), nb::arg("n"), nb::arg("dt"), nb::arg("turn"),
        nb::arg("on").noconvert(), nb::arg("out").noconvert(),
        nb::call_guard<nb::gil_scoped_release>(),
        "One ball flight into `out`, (n + 1, 9) rows of p, v, a (catchmap/flight.hpp).");
}
