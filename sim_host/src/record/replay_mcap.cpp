// The run's recording (replay.hpp) as an MCAP log for Foxglove / Lichtblick: one channel
// per quantity, JSON messages with a JSON Schema each. The frames use the schema name
// and fields of Foxglove's FrameTransforms, so the 3D panel shows the DH frames.
#include <cmath>
#include <nlohmann/json.hpp>

#include "record/mcap_writer.hpp"
#include "record/replay.hpp"

namespace lwrctl::sim {

namespace {

using nlohmann::json;

json number_array(int n) {
  return {{"type", "array"}, {"items", {{"type", "number"}}}, {"minItems", n}, {"maxItems", n}};
}
json xyz() {
  return {
      {"type", "object"},
      {"properties",
       {{"x", {{"type", "number"}}}, {"y", {{"type", "number"}}}, {"z", {{"type", "number"}}}}}};
}
json time_schema() {
  return {{"type", "object"},
          {"properties", {{"sec", {{"type", "integer"}}}, {"nsec", {{"type", "integer"}}}}}};
}
json object_schema(const std::string& title, json props) {
  props["timestamp"] = time_schema();
  return {{"$schema", "https://json-schema.org/draft/2020-12/schema"},
          {"title", title},
          {"type", "object"},
          {"properties", std::move(props)}};
}
json stamp(std::uint64_t ns) { return {{"sec", ns / 1000000000u}, {"nsec", ns % 1000000000u}}; }
json xyz_of(const double* v) { return {{"x", v[0]}, {"y", v[1]}, {"z", v[2]}}; }
json vec_of(const double* v, int n) { return std::vector<double>(v, v + n); }

const char* kModeNames[] = {"not started", "tasks",    "to impedance",
                            "impedance",   "to tasks", "safe hold",
                            "hold torque", "fault",    "collision reaction"};
const char* mode_name(int m) {
  return m >= 0 && m < static_cast<int>(std::size(kModeNames)) ? kModeNames[m] : "?";
}
const char* kClassNames[] = {"none", "contact", "collision"};

}  // namespace

std::filesystem::path ReplayRecorder::write_mcap(const std::filesystem::path& file) const {
  McapWriter w(file);
  const json joint_names = {"joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "joint7"};

  const auto s_joint =
      w.add_schema("lwrctl.JointState",
                   object_schema("Joint positions of the arm (measured), rad",
                                 {{"name", {{"type", "array"}, {"items", {{"type", "string"}}}}},
                                  {"position", number_array(7)}})
                       .dump());
  json quat = {{"type", "object"},
               {"properties",
                {{"x", {{"type", "number"}}},
                 {"y", {{"type", "number"}}},
                 {"z", {{"type", "number"}}},
                 {"w", {{"type", "number"}}}}}};
  json transform = {{"type", "object"},
                    {"properties",
                     {{"timestamp", time_schema()},
                      {"parent_frame_id", {{"type", "string"}}},
                      {"child_frame_id", {{"type", "string"}}},
                      {"translation", xyz()},
                      {"rotation", quat}}}};
  json tf_props;
  tf_props["transforms"] = {{"type", "array"}, {"items", transform}};
  const auto s_tf =
      w.add_schema("foxglove.FrameTransforms",
                   json{{"$schema", "https://json-schema.org/draft/2020-12/schema"},
                        {"title", "DH frames 0..7 of the plant (Bullet), world frame"},
                        {"type", "object"},
                        {"properties", tf_props}}
                       .dump());
  const auto s_forces =
      w.add_schema("lwrctl.Forces",
                   object_schema("Forces, world frame, N",
                                 {{"f_tip_measured", xyz()},
                                  {"f_contact_true", xyz()},
                                  {"pushes", {{"type", "array"}, {"items", {{"type", "object"}}}}}})
                       .dump());
  const auto s_resid =
      w.add_schema("lwrctl.Residual",
                   object_schema("Observer residual r (eq. 21) and tau_ext estimate vs truth, N m",
                                 {{"residual", number_array(7)},
                                  {"tau_ext_estimate", number_array(7)},
                                  {"tau_ext_true", number_array(7)}})
                       .dump());
  const auto s_tasks =
      w.add_schema("lwrctl.TaskErrors",
                   object_schema("Task error norms (plant truth), m or N",
                                 {{"labels", {{"type", "array"}, {"items", {{"type", "string"}}}}},
                                  {"error", {{"type", "array"}, {"items", {{"type", "number"}}}}}})
                       .dump());
  const auto s_mode = w.add_schema(
      "lwrctl.Mode",
      object_schema("Controller mode (firmware::Mode)", {{"mode", {{"type", "integer"}}},
                                                         {"name", {{"type", "string"}}},
                                                         {"fallback_blend", {{"type", "number"}}}})
          .dump());
  const auto s_event =
      w.add_schema("lwrctl.CollisionEvent",
                   object_schema("A change of the mode or of the collision pipeline's report",
                                 {{"mode", {{"type", "string"}}},
                                  {"contact_class", {{"type", "string"}}},
                                  {"link", {{"type", "integer"}}},
                                  {"reacting", {{"type", "boolean"}}}})
                       .dump());

  const auto c_joint = w.add_channel("/joint_states", s_joint);
  const auto c_tf = w.add_channel("/tf", s_tf);
  const auto c_forces = w.add_channel("/forces", s_forces);
  const auto c_resid = w.add_channel("/residual", s_resid);
  const auto c_tasks = w.add_channel("/task_errors", s_tasks);
  const auto c_mode = w.add_channel("/mode", s_mode);
  const auto c_event = w.add_channel("/collision_events", s_event);

  const Series& frames = get("frames");
  const Series& q = get("q");
  const Series& fm = get("f_tip");
  const Series& fc = get("f_contact");
  const Series& pp = get("push_point");
  const Series& pf = get("push_force");
  const Series& rs = get("residual");
  const Series& te = get("tau_ext_est");
  const Series& tt = get("tau_ext_true");
  const Series& er = get("task_error");
  const Series& bl = get("fallback_blend");
  const std::size_t np = static_cast<std::size_t>(pp.stride / 3);
  const json labels = task_labels();

  // Events and samples merged in time order (log times must not go back within a chunk
  // for the index to be useful; they are from one monotonic run).
  std::size_t ei = 0;
  auto ns_of = [](double t) { return static_cast<std::uint64_t>(std::llround(t * 1e9)); };
  auto flush_events = [&](double up_to) {
    for (; ei < events().size() && events()[ei].t <= up_to; ++ei) {
      const ReplayEvent& e = events()[ei];
      const std::uint64_t ns = ns_of(e.t);
      w.write_message(
          c_event, ns,
          json{{"timestamp", stamp(ns)},
               {"mode", mode_name(e.mode)},
               {"contact_class", e.contact_class < 3 ? kClassNames[e.contact_class] : "?"},
               {"link", e.link},
               {"reacting", e.reacting}}
              .dump());
    }
  };
  for (std::size_t k = 0; k < times().size(); ++k) {
    const double t = times()[k];
    flush_events(t);
    const std::uint64_t ns = ns_of(t);
    const json ts = stamp(ns);
    w.write_message(
        c_joint, ns,
        json{{"timestamp", ts}, {"name", joint_names}, {"position", vec_of(&q.v[k * 7], 7)}}
            .dump());
    json tfs = json::array();
    for (int i = 0; i <= kJoints; ++i) {
      const double* f = &frames.v[k * 56 + static_cast<std::size_t>(i) * 7];
      tfs.push_back({{"timestamp", ts},
                     {"parent_frame_id", "world"},
                     {"child_frame_id", "dh" + std::to_string(i)},
                     {"translation", xyz_of(f)},
                     {"rotation", {{"x", f[3]}, {"y", f[4]}, {"z", f[5]}, {"w", f[6]}}}});
    }
    w.write_message(c_tf, ns, json{{"transforms", tfs}}.dump());
    json pushes = json::array();
    for (std::size_t i = 0; i < np; ++i)
      pushes.push_back({{"interval", sc_.pushes[i].interval},
                        {"link", sc_.pushes[i].link},
                        {"point", xyz_of(&pp.v[k * static_cast<std::size_t>(pp.stride) + 3 * i])},
                        {"force", xyz_of(&pf.v[k * static_cast<std::size_t>(pf.stride) + 3 * i])}});
    w.write_message(c_forces, ns,
                    json{{"timestamp", ts},
                         {"f_tip_measured", xyz_of(&fm.v[k * 3])},
                         {"f_contact_true", xyz_of(&fc.v[k * 3])},
                         {"pushes", pushes}}
                        .dump());
    w.write_message(c_resid, ns,
                    json{{"timestamp", ts},
                         {"residual", vec_of(&rs.v[k * 7], 7)},
                         {"tau_ext_estimate", vec_of(&te.v[k * 7], 7)},
                         {"tau_ext_true", vec_of(&tt.v[k * 7], 7)}}
                        .dump());
    const std::size_t nt = static_cast<std::size_t>(er.stride);
    w.write_message(
        c_tasks, ns,
        json{{"timestamp", ts},
             {"labels", labels},
             {"error", std::vector<double>(er.v.begin() + static_cast<long>(k * nt),
                                           er.v.begin() + static_cast<long>((k + 1) * nt))}}
            .dump());
    w.write_message(c_mode, ns,
                    json{{"timestamp", ts},
                         {"mode", modes()[k]},
                         {"name", mode_name(modes()[k])},
                         {"fallback_blend", bl.v[k]}}
                        .dump());
  }
  flush_events(1e300);
  w.finish();
  return file;
}

}  // namespace lwrctl::sim
