#include "projctl/description.hpp"

#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include "projctl/linalg.hpp"

namespace projctl {

namespace {

class Reader {
 public:
  explicit Reader(std::istream& in, std::string path) : in_(in), path_(std::move(path)) {}

  void expect(const std::string& key) {
    std::string word;
    if (!(in_ >> word) || word != key) fail(key, "missing (found '" + word + "')");
  }
  template <class T>
  T number(const std::string& key) {
    T value;
    if (!(in_ >> value)) fail(key, "expected a number");
    return value;
  }
  Vec vector(const std::string& key) {
    expect(key);
    const long n = number<long>(key);
    if (n < 0) fail(key, "negative size");
    Vec v(n);
    for (long i = 0; i < n; ++i) v(i) = number<double>(key);
    return v;
  }
  std::vector<int> indices(const std::string& key) {
    const Vec v = vector(key);
    std::vector<int> out(static_cast<size_t>(v.size()));
    for (Eigen::Index i = 0; i < v.size(); ++i) out[static_cast<size_t>(i)] = static_cast<int>(v(i));
    return out;
  }
  Mat matrix(const std::string& key) {
    expect(key);
    const long r = number<long>(key), c = number<long>(key);
    if (r < 0 || c < 0) fail(key, "negative size");
    Mat M(r, c);
    for (long i = 0; i < r; ++i)
      for (long j = 0; j < c; ++j) M(i, j) = number<double>(key);
    return M;
  }
  std::string word(const std::string& key) {
    std::string w;
    if (!(in_ >> w)) fail(key, "expected a word");
    return w;
  }
  std::string rest(const std::string& key, long bytes) {
    in_.get();  // the newline after the byte count
    std::string text(static_cast<size_t>(bytes), '\0');
    if (!in_.read(&text[0], bytes)) fail(key, "shorter than its byte count");
    return text;
  }
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::runtime_error(path_ + ": record '" + key + "': " + what);
  }

 private:
  std::istream& in_;
  std::string path_;
};

}  // namespace

Description load_description(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw std::runtime_error(path + ": cannot open the description");
  Reader rd(file, path);
  rd.expect("projctl-description");
  const int version = rd.number<int>("projctl-description");
  if (version < 1 || version > 6) rd.fail("projctl-description", "unknown version (1 to 6 expected)");
  rd.expect("sizes");
  PlanSizes s;
  s.closure_frames = rd.number<int>("sizes");
  s.frames = rd.number<int>("sizes");
  s.closure_maps = rd.number<int>("sizes");
  s.maps = rd.number<int>("sizes");
  s.r = rd.number<int>("sizes");
  s.rows = rd.number<int>("sizes");
  rd.expect("task");
  const int task_start = rd.number<int>("task"), task_stop = rd.number<int>("task");
  const std::vector<int> frame_ids = rd.indices("frames");
  rd.expect("maps");
  const long K = rd.number<long>("maps");
  std::vector<FrameMap> maps(static_cast<size_t>(K));
  for (auto& mp : maps) {
    mp.ia = rd.number<int>("maps");
    mp.ib = rd.number<int>("maps");
    mp.nt = rd.number<int>("maps");
    mp.nr = rd.number<int>("maps");
    mp.row = rd.number<int>("maps");
    for (int i = 0; i < 3; ++i) mp.rc[i] = rd.number<int>("maps");
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) mp.S(i, j) = rd.number<double>("maps");
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) mp.Rt(i, j) = rd.number<double>("maps");
    for (int i = 0; i < 3; ++i) mp.pt(i) = rd.number<double>("maps");
  }
  LawParams law;
  rd.expect("law");
  if (version >= 4) {
    law.law = &law_named(rd.word("law"));
  } else {  // version 3 and earlier: the law's code, 0 paper, 1 consistent, 2 setpoint
    static const char* const kCodes[] = {"paper", "consistent", "setpoint"};
    const int code = rd.number<int>("law");
    if (code < 0 || code > 2) rd.fail("law", "unknown law");
    law.law = &law_named(kCodes[code]);
  }
  law.damping = rd.number<double>("law");
  law.rtol = rd.number<double>("law");
  law.Kp = rd.matrix("Kp");
  law.Kd = rd.matrix("Kd");
  law.active = rd.indices("active");
  law.passive = rd.indices("passive");
  if (version >= 6) law.hub = rd.indices("hub");  // (before: none, the null space by its other routes)
  EstimatorParams est;
  est.Kw = rd.matrix("Kw");
  rd.expect("estimator");
  est.dynamic = rd.number<int>("estimator") != 0;
  est.jump_threshold = rd.number<double>("estimator");
  est.jump_time = rd.number<double>("estimator");
  const double max_gap = rd.number<double>("estimator");
  rd.expect("singular_margin");
  const double margin = rd.number<double>("singular_margin");
  rd.expect("rate");
  const double rate = rd.number<double>("rate");
  const Vec home = rd.vector("home");
  Drives drives;
  if (version >= 2) {  // the drives: encoder offsets and motor friction (empty vectors: none)
    drives.offset = rd.vector("encoder_offset");
    drives.viscous = rd.vector("viscous");
    drives.coulomb = rd.vector("coulomb");
    rd.expect("friction_velocity");
    drives.velocity = rd.number<double>("friction_velocity");
  }
  AllocationSettings alloc;
  Vec cap;
  if (version >= 3) {  // the allocation and its limits, the near-singular torque cap (empty vectors: none)
    rd.expect("allocation");
    const std::string method = rd.word("allocation");
    try {
      alloc.method = method_from_name(method);
    } catch (const std::invalid_argument& e) {
      rd.fail("allocation", e.what());
    }
    alloc.limit = rd.vector("limit");
    alloc.weights = rd.vector("weights");
    alloc.signs = rd.vector("signs");
    alloc.floor = rd.vector("floor");
    alloc.internal = rd.vector("internal");
    cap = rd.vector("singular_cap");
  }
  std::vector<Contact> contacts;
  if (version >= 5) {  // the contacts a legged robot stands on (count 0: none)
    rd.expect("contacts");
    const long count = rd.number<long>("contacts");
    if (count < 0) rd.fail("contacts", "negative count");
    contacts.resize(static_cast<size_t>(count));
    for (Contact& c : contacts) {
      rd.expect("contact");
      c.row = rd.number<int>("contact");
      c.size = rd.number<int>("contact");
      c.mu = rd.number<double>("contact");
      c.min_normal = rd.number<double>("contact");
      c.faces = rd.number<int>("contact");
      c.flat = rd.number<int>("contact") != 0;
      c.half_length = rd.number<double>("contact");
      c.half_width = rd.number<double>("contact");
      c.torsion = rd.number<double>("contact");
      c.weight = rd.number<double>("contact");
      const long name_bytes = rd.number<long>("contact");
      if (name_bytes < 0) rd.fail("contact", "negative name length");
      c.name = rd.rest("contact", name_bytes);
      c.wrench = rd.matrix("wrench");
    }
  }
  Target target;
  rd.expect("target");
  target.kind = rd.number<int>("target");
  if (target.kind < kTargetExplicit || target.kind > kTargetPiecewise) rd.fail("target", "unknown target kind");
  target.t0 = rd.number<double>("target");
  target.h = rd.number<double>("target");
  target.p0 = rd.vector("p0");
  target.p1 = rd.vector("p1");
  target.p2 = rd.vector("p2");
  target.p3 = rd.vector("p3");
  target.table = rd.matrix("table");
  rd.expect("model");
  const long bytes = rd.number<long>("model");
  const std::string text = rd.rest("model", bytes);
  const int k = task_stop - task_start;
  if (law.Kp.rows() != k || law.Kp.cols() != k || law.Kd.rows() != k || law.Kd.cols() != k)
    rd.fail("Kp", "gains must be k x k for the task's k = " + std::to_string(k));
  if (est.Kw.rows() != s.r || est.Kw.cols() != s.r) rd.fail("Kw", "must be r x r");
  if (target.kind == kTargetTable && target.table.cols() != 3 * k) rd.fail("table", "needs 3 k columns");
  if (target.kind == kTargetPiecewise) {
    const Eigen::Index segments = target.p0.size() - 1;
    if (segments < 1 || target.table.cols() != k || target.table.rows() == 0 || target.table.rows() % segments)
      rd.fail("table", "a piecewise target needs knots and k columns of coefficients, a block of rows per segment");
    for (Eigen::Index i = 0; i < segments; ++i)
      if (!(target.p0(i + 1) > target.p0(i))) rd.fail("p0", "the knots must increase");
  } else if (target.kind != kTargetTable &&
             (target.p0.size() != k || target.p1.size() != k || target.p2.size() != k)) {
    rd.fail("p0", "target vectors must have the task's size");
  }

  Description d;
  std::vector<pinocchio::FrameIndex> ids(frame_ids.begin(), frame_ids.end());
  d.evaluator = std::make_shared<Evaluator>(Evaluator::from_text(text, ids, maps, s));
  if (home.size() != d.evaluator->nq()) rd.fail("home", "must have the model's nq entries");
  for (int i : law.active)
    if (i < 0 || i >= d.evaluator->nv()) rd.fail("active", "index out of range");
  for (int i : law.passive)
    if (i < 0 || i >= d.evaluator->nv()) rd.fail("passive", "index out of range");
  std::vector<int> at;  // (the hub's places among the passive joints: none missing)
  if (!positions(law.hub, law.passive, at)) rd.fail("hub", "every entry must be a passive coordinate (a floating base's)");
  d.active = law.active;
  d.passive = law.passive;
  alloc.rtol = law.rtol;
  auto ctrl = std::make_shared<Controller>(d.evaluator, task_start, task_stop, law, est, margin);
  try {
    ctrl->actuation().set_allocation(alloc, static_cast<Eigen::Index>(law.active.size()));
    ctrl->actuation().set_singular_cap(cap);
    ctrl->actuation().set_period(rate > 0.0 ? 1.0 / rate : 0.0);  // the runaway rule's period
  } catch (const std::invalid_argument& e) {
    rd.fail("allocation", e.what());
  }
  if (!contacts.empty()) {
    try {
      ctrl->actuation().set_contacts(ContactSet(std::move(contacts), s.r));
    } catch (const std::invalid_argument& e) {
      rd.fail("contacts", e.what());
    }
  }
  d.controller = std::make_shared<RealtimeController>(ctrl, target, home, max_gap);
  try {
    d.controller->set_drives(drives);
  } catch (const std::invalid_argument& e) {
    rd.fail("encoder_offset", e.what());
  }
  d.rate = rate;
  d.home = home;
  return d;
}

}  // namespace projctl
