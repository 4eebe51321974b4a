// Pinocchio's text serialization, in its own translation unit: its Boost.Serialization
// headers cost more to compile than the rest of the core together.
#include <pinocchio/serialization.hpp>

#include "projctl/evaluator.hpp"

namespace projctl {

Evaluator Evaluator::from_text(const std::string& model_text, std::vector<pinocchio::FrameIndex> frames,
                               std::vector<FrameMap> maps, PlanSizes sizes) {
  pinocchio::Model model;
  model.loadFromString(model_text);
  return Evaluator(model, std::move(frames), std::move(maps), sizes);
}

}  // namespace projctl
