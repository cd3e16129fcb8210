#pragma once
// Compile-time task stack (paper section 3): the number of priority levels, each
// level's dimension and the kinds of its rows are template parameters, so every
// matrix of the projection chain (eq. 6-15) has a fixed size.
//
//   TaskStack<Level<T11, T12, ...>, Level<T21, ...>, ...>
//
// lists the main levels 1 .. r-1 in priority order; level r (the null-space
// compliance of eq. 26, dimension n_r = 7 - sum of the main dimensions) is always
// present and implicit. One Level may stack rows of different kinds (Case I: a
// force row and two position rows at the tool tip).
//
// Tasks are numbered in declaration order over the whole stack ("flat task
// index"); Config::tasks and Output::task_error use that index.
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>

#include "lwrctl/model/types.hpp"

namespace lwrctl::firmware {

using model::Mat3;
using model::Mat67;
using model::Mat7;
using model::Vec3;
using model::Vec6;
using model::Vec7;

inline constexpr int kDof = 7;  // n

enum class TaskKind : std::uint8_t {
  kPosition,     // eq. 24: x, y and/or z of a point, base frame
  kForce,        // eq. 23: force along one base axis at the tool tip (hybrid force/position)
  kOrientation,  // eq. 25: unit-quaternion orientation of the tool frame (3 rows)
};

enum class TaskPoint : std::uint8_t {
  kToolTip,  // model Frame::kTool (tool tip, d7 + tool_tip_in_flange along z7)
  kWrist,    // model Frame::kWrist: origin of DH frame 5, "end of link 5"
};

// Axis masks of position tasks, base frame.
namespace axis {
inline constexpr std::uint8_t kX = 1;
inline constexpr std::uint8_t kY = 2;
inline constexpr std::uint8_t kZ = 4;
inline constexpr std::uint8_t kXY = kX | kY;
inline constexpr std::uint8_t kXYZ = kX | kY | kZ;
}  // namespace axis

template <TaskPoint P, std::uint8_t Axes>
struct PositionTask {
  static_assert(Axes != 0 && Axes <= axis::kXYZ, "axis mask must be a non-empty subset of xyz");
  static constexpr TaskKind kind = TaskKind::kPosition;
  static constexpr TaskPoint point = P;
  static constexpr std::uint8_t axes = Axes;
  static constexpr int dim = std::popcount(Axes);
};

// Force along one base-frame axis at the tool tip. The controlled force is the
// force the robot applies to the environment (architecture.md, eq. 40), so
// pressing down on a platform is a negative z force.
template <std::uint8_t Axis>
struct ForceTask {
  static_assert(std::popcount(Axis) == 1 && Axis <= axis::kZ, "a force task has exactly one axis");
  static constexpr TaskKind kind = TaskKind::kForce;
  static constexpr TaskPoint point = TaskPoint::kToolTip;
  static constexpr std::uint8_t axes = Axis;
  static constexpr int dim = 1;
};

// Orientation of the tool frame (rotation rows 3-5 of its geometric Jacobian).
struct OrientationTask {
  static constexpr TaskKind kind = TaskKind::kOrientation;
  static constexpr TaskPoint point = TaskPoint::kToolTip;
  static constexpr std::uint8_t axes = axis::kXYZ;
  static constexpr int dim = 3;
};

// Description of one task of the stack (constexpr, for run-time loops).
struct TaskSpec {
  TaskKind kind;
  TaskPoint point;
  std::uint8_t axes;
  std::uint8_t level;      // 0-based main level
  std::uint8_t first_row;  // first row inside its level
  std::uint8_t dim;
};

// One row of a level: which row of which point's 6x7 geometric Jacobian it is.
struct RowSpec {
  TaskKind kind;
  TaskPoint point;
  std::uint8_t component;  // 0-2 linear x, y, z; 3-5 angular x, y, z
  std::uint8_t task;       // flat task index
  std::uint8_t task_row;   // 0-based row within its task
};

template <class... Tasks>
struct Level {
  static_assert(sizeof...(Tasks) > 0, "a level needs at least one task");
  static constexpr int dim = (Tasks::dim + ...);
  static constexpr int num_tasks = static_cast<int>(sizeof...(Tasks));
};

namespace detail {
template <class T>
constexpr void append_task_rows(TaskSpec* tasks, RowSpec* rows, int& task, int& row, int level,
                                int& level_row) {
  tasks[task] = TaskSpec{T::kind, T::point, T::axes, static_cast<std::uint8_t>(level),
                         static_cast<std::uint8_t>(level_row), static_cast<std::uint8_t>(T::dim)};
  int task_row = 0;
  for (int c = 0; c < 3; ++c) {
    if ((T::axes & (1u << c)) == 0) continue;
    const int component = T::kind == TaskKind::kOrientation ? 3 + c : c;
    rows[row] = RowSpec{T::kind, T::point, static_cast<std::uint8_t>(component),
                        static_cast<std::uint8_t>(task), static_cast<std::uint8_t>(task_row)};
    ++row;
    ++task_row;
    ++level_row;
  }
  ++task;
}

template <class L>
struct LevelRows;
template <class... Tasks>
struct LevelRows<Level<Tasks...>> {
  static constexpr void append(TaskSpec* tasks, RowSpec* rows, int& task, int& row, int level) {
    int level_row = 0;
    (append_task_rows<Tasks>(tasks, rows, task, row, level, level_row), ...);
  }
};
}  // namespace detail

template <class... Levels>
struct TaskStack {
  static_assert(sizeof...(Levels) >= 1, "at least one main level");
  static constexpr int kMainLevels = static_cast<int>(sizeof...(Levels));  // r - 1
  static constexpr int kLevels = kMainLevels + 1;                          // r
  static constexpr std::array<int, sizeof...(Levels)> kDims = {Levels::dim...};
  static constexpr int kMainDim = (Levels::dim + ...);  // sum n_i, i < r
  static constexpr int kNullDim = kDof - kMainDim;      // n_r
  static_assert(kNullDim >= 1, "the main tasks must leave a null space (n_r >= 1)");
  static constexpr int kNumTasks = (Levels::num_tasks + ...);

  // Cumulative row count of levels 0..i (rows of J_aug,i+1, eq. 7).
  static constexpr int aug_dim(int level) {
    int m = 0;
    for (int i = 0; i <= level; ++i) m += kDims[static_cast<std::size_t>(i)];
    return m;
  }
  // First row of each level in the list of all main rows (kTables.rows).
  static constexpr std::array<int, sizeof...(Levels)> kFirstRow = [] {
    std::array<int, sizeof...(Levels)> f{};
    for (std::size_t i = 1; i < f.size(); ++i) f[i] = f[i - 1] + kDims[i - 1];
    return f;
  }();

  struct Tables {
    std::array<TaskSpec, static_cast<std::size_t>(kNumTasks)> tasks{};
    std::array<RowSpec, static_cast<std::size_t>(kMainDim)> rows{};  // all main rows, level by level
  };
  static constexpr Tables make_tables() {
    Tables t{};
    int task = 0;
    int row = 0;
    int level = 0;
    ((detail::LevelRows<Levels>::append(t.tasks.data(), t.rows.data(), task, row, level), ++level),
     ...);
    return t;
  }
  static constexpr Tables kTables = make_tables();

  static constexpr bool has_force_task() {
    for (const auto& t : kTables.tasks)
      if (t.kind == TaskKind::kForce) return true;
    return false;
  }
  static constexpr bool kHasForceTask = has_force_task();

  // Base axes (axis mask) along which some force task controls the contact force.
  static constexpr std::uint8_t force_axes() {
    std::uint8_t m = 0;
    for (const auto& t : kTables.tasks)
      if (t.kind == TaskKind::kForce) m = static_cast<std::uint8_t>(m | t.axes);
    return m;
  }
  static constexpr std::uint8_t kForceAxes = force_axes();
};

// Calls f(std::integral_constant<int, I>{}) for the main levels I = 0 .. r-2 in
// priority order, so that each level's body sees its fixed sizes at compile time:
//   for_each_level<Stack>([&](auto level) { constexpr int i = decltype(level)::value; ... });
template <class Stack, class F>
constexpr void for_each_level(F&& f) {
  [&]<int... I>(std::integer_sequence<int, I...>) {
    (f(std::integral_constant<int, I>{}), ...);
  }(std::make_integer_sequence<int, Stack::kMainLevels>{});
}

}  // namespace lwrctl::firmware
