// A controller description: everything a C++ loop needs to run the same tracking controller
// as Python, written by projctl (`projctl export`, projctl.control.description) and read here.
//
// A text file of named records, numbers in full precision (round-trip exact):
//   projctl-description 6   (versions 1 and 2, without the drives' or the allocation's
//                            records, are read too: minimum norm, no limits; versions 1-3
//                            give the law by its code; versions 1-4 have no contacts;
//                            versions 1-5 no hub)
//   sizes <closure_frames> <frames> <closure_maps> <maps> <r> <rows>
//   task <start> <stop>
//   frames <F> <pinocchio frame ids...>
//   maps <K>, then K lines: ia ib nt nr row rc0 rc1 rc2, S (9), Rt (9), pt (3)
//   law <paper | consistent | setpoint> <damping> <rtol>; Kp, Kd, Kw: <rows> <cols> <values, row-major>
//   active, passive, hub, home: <count> <values...> (hub: LawParams::hub, a floating base's
//     coordinates, all passive; count 0: none)
//   estimator <dynamic> <jump_threshold> <jump_time> <max_gap>
//   singular_margin <value>; rate <Hz>
//   encoder_offset, viscous, coulomb: <count> <values...> (count 0: none); friction_velocity <rad/s>
//     (the Drives of controller.hpp: the readings' offsets removed, the motors' friction added)
//   allocation <min-norm | bounded | min-max | weighted | preload>; limit, weights, signs,
//     floor, internal, singular_cap: <count> <values...> (count 0: none; allocation.hpp)
//   contacts <K>, then K of: contact <row> <size> <mu> <min_normal> <faces> <flat 0|1>
//     <half_length> <half_width> <torsion> <weight> <name's bytes> <name>, and its
//     wrench: <6> <size> <values, row-major> (contact.hpp's Contact; K 0: no contacts)
//   target <kind> <t0> <h>; p0..p3: vectors; table: matrix (law.hpp's Target: explicit, sine,
//     table or piecewise polynomials)
//   model <bytes>, a newline, then Pinocchio's text serialization of the model.
#pragma once

#include <memory>
#include <string>

#include "projctl/controller.hpp"

namespace projctl {

struct Description {
  std::shared_ptr<Evaluator> evaluator;
  std::shared_ptr<RealtimeController> controller;
  double rate = 1000.0;  // [Hz]
  Vec home;              // the mechanism's home configuration
  std::vector<int> active, passive;
};

/// Read a description; throws std::runtime_error naming the record that is wrong.
Description load_description(const std::string& path);

}  // namespace projctl
