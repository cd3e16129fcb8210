#include "lwrctl/sim/plant.hpp"

#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <BulletCollision/CollisionShapes/btCylinderShape.h>
#include <BulletCollision/CollisionShapes/btSphereShape.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <btBulletDynamicsCommon.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace lwrctl::sim {
namespace {

// Collision filter groups: robot links collide only with the environment, never with
// each other (adjacent cylinders overlap at the joints by construction).
constexpr int kGroupRobot = 1 << 6;
constexpr int kGroupEnv = 1 << 7;

btVector3 bt(const Vec3& v) { return {v.x(), v.y(), v.z()}; }
Vec3 eig(const btVector3& v) { return {v.x(), v.y(), v.z()}; }
btMatrix3x3 bt(const Mat3& m) {
  return {m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)};
}
Mat3 eig(const btMatrix3x3& m) {
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = m[i][j];
  return r;
}

void dh_zero(const DhRow& r, Mat3& R, Vec3& t) {
  const double ct = std::cos(r.theta_offset), st = std::sin(r.theta_offset);
  const double ca = std::cos(r.alpha), sa = std::sin(r.alpha);
  R << ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0, sa, ca;
  t << r.a * ct, r.a * st, r.d;
}

}  // namespace

double Push::scale(double t) const {
  if (t < t_start || t > t_end) return 0.0;
  const double r = std::max(ramp, 1e-9);
  const double up = std::clamp((t - t_start) / r, 0.0, 1.0);
  const double down = std::clamp((t_end - t) / r, 0.0, 1.0);
  const double s = std::min(up, down);
  return 0.5 - 0.5 * std::cos(std::numbers::pi * s);  // C1-smooth ramp
}

struct Plant::Bullet {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btMultiBodyConstraintSolver solver;
  btMultiBodyDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  std::unique_ptr<btMultiBody> mb;
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders;
  std::vector<std::unique_ptr<btMultiBodyJointMotor>> motors;
  std::unique_ptr<btCollisionObject> platform;
  std::vector<std::unique_ptr<btRigidBody>> impactors;  // PlantOptions::impactors
  btTransform tool_center_in_link7;  // Bullet link-7 frame
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;

  Bullet() = default;
  ~Bullet() {
    for (auto& m : motors) world.removeMultiBodyConstraint(m.get());
    if (platform) world.removeCollisionObject(platform.get());
    for (auto& b : impactors) world.removeRigidBody(b.get());
    for (auto& c : colliders) world.removeCollisionObject(c.get());
    if (mb) world.removeMultiBody(mb.get());
  }
  void sync() {
    mb->forwardKinematics(scratch_q, scratch_m);
    mb->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);
  }
};

Plant::Plant(const RobotDescription& d, const PlantOptions& o)
    : desc_(d), opt_(o), bt_(std::make_unique<Bullet>()), rng_(o.sensor.seed) {
  if (!(o.dt > 0)) throw std::invalid_argument("plant: dt must be positive");
  auto& w = bt_->world;
  w.setGravity(bt(d.gravity));
  w.getSolverInfo().m_numIterations = o.solver_iterations;
  w.getSolverInfo().m_solverMode |=
      SOLVER_USE_2_FRICTION_DIRECTIONS | SOLVER_DISABLE_VELOCITY_DEPENDENT_FRICTION_DIRECTION;

  // Fixed base at the world origin (DH frame 0), no sleeping.
  bt_->mb = std::make_unique<btMultiBody>(kJoints, 0.0, btVector3(0, 0, 0), true, false);
  btMultiBody& mb = *bt_->mb;
  mb.setBaseWorldTransform(btTransform::getIdentity());

  // Bullet puts each link frame at the link COM with axes along the principal axes of
  // inertia (diagonal inertia). principal_[i] holds those axes in DH frame i+1.
  std::array<Vec3, kJoints> pm;
  for (std::size_t i = 0; i < kJoints; ++i) {
    Eigen::SelfAdjointEigenSolver<Mat3> es(d.links[i].inertia_about_com);
    Mat3 P = es.eigenvectors();
    if (P.determinant() < 0) P.col(2) *= -1.0;
    principal_[i] = P;
    pm[i] = es.eigenvalues();
  }
  const double ms = o.mismatch.mass_scale, is = o.mismatch.inertia_scale;
  for (std::size_t k = 0; k < kJoints; ++k) {  // Bullet link k = robot link k + 1
    Mat3 R0;
    Vec3 t0;
    dh_zero(d.dh[k], R0, t0);  // DH frame k+1 in DH frame k at q = 0
    const Mat3& P = principal_[k];
    const Mat3 Pparent = k == 0 ? Mat3::Identity() : principal_[k - 1];
    const Vec3 cparent = k == 0 ? Vec3::Zero() : d.links[k - 1].com;
    // Everything in DH frame k (the frame whose z axis is joint k+1):
    const Mat3 R_this = R0 * P;                      // this link's Bullet axes
    const Mat3 R_parent_this = Pparent.transpose() * R_this;
    btQuaternion rot_parent_to_this;
    bt(Mat3(R_parent_this.transpose())).getRotation(rot_parent_to_this);
    const Vec3 axis_this = R_this.transpose() * Vec3::UnitZ();
    const Vec3 parent_com_to_pivot = Pparent.transpose() * (-cparent);  // pivot: origin of DH frame k
    const Vec3 pivot_to_com = R_this.transpose() * (t0 + R0 * d.links[k].com);
    const int ki = static_cast<int>(k);
    const double msk = ms * o.mismatch.link_mass_scale[ki];
    mb.setupRevolute(ki, d.links[k].mass * msk, bt(Vec3(pm[k] * msk * is)), ki - 1, rot_parent_to_this,
                     bt(axis_this), bt(parent_com_to_pivot), bt(pivot_to_com), true);
  }
  mb.finalizeMultiDof();
  // Bullet's defaults (0.04) would act as a phantom external torque.
  mb.setLinearDamping(0.0);
  mb.setAngularDamping(0.0);
  mb.setUseGyroTerm(true);
  mb.setHasSelfCollision(false);
  mb.setCanSleep(false);
  w.addMultiBody(&mb);

  // Collision shapes: the geometry cylinders (centred on the COM, axis = the principal
  // axis with the cylinder's axial moment m r^2 / 2); link 7 carries the tool sphere.
  for (std::size_t k = 0; k < kJoints; ++k) {
    const LinkDescription& L = d.links[k];
    auto compound = std::make_unique<btCompoundShape>();
    std::unique_ptr<btCollisionShape> child;
    btTransform local = btTransform::getIdentity();
    if (k + 1 < kJoints) {
      const double axial = 0.5 * L.mass * L.radius * L.radius;
      Eigen::Index ax = 0;
      (pm[k].array() - axial).abs().minCoeff(&ax);
      const double h = 0.5 * L.length, r = L.radius;
      shapes_[k] = {L.com, principal_[k].col(ax), h, r};
      if (ax == 0) child = std::make_unique<btCylinderShapeX>(btVector3(h, r, r));
      else if (ax == 1) child = std::make_unique<btCylinderShape>(btVector3(r, h, r));
      else child = std::make_unique<btCylinderShapeZ>(btVector3(r, r, h));
    } else {
      child = std::make_unique<btSphereShape>(o.tool_radius);
      shapes_[k] = {d.tool_tip_in_flange - o.tool_radius * Vec3::UnitZ(), Vec3::UnitZ(), 0.0,
                    o.tool_radius};
      const Vec3 c = d.tool_tip_in_flange - o.tool_radius * Vec3::UnitZ() - L.com;
      local.setOrigin(bt(Vec3(principal_[k].transpose() * c)));
      bt_->tool_center_in_link7 = local;
    }
    child->setMargin(0.0005);
    compound->addChildShape(local, child.get());
    auto col = std::make_unique<btMultiBodyLinkCollider>(&mb, static_cast<int>(k));
    col->setCollisionShape(compound.get());
    // Stiffness "infinite" and damping 0 on the robot side so the combined contact
    // parameters are exactly the platform's K_env, C_env (Bullet adds dampings and
    // combines stiffnesses in series).
    col->setContactStiffnessAndDamping(BT_LARGE_FLOAT, 0.0);
    col->setFriction(1.0);
    col->setRestitution(0.0);
    col->setActivationState(DISABLE_DEACTIVATION);
    w.addCollisionObject(col.get(), kGroupRobot, kGroupEnv);
    mb.getLink(static_cast<int>(k)).m_collider = col.get();
    bt_->shapes.push_back(std::move(child));
    bt_->shapes.push_back(std::move(compound));
    bt_->colliders.push_back(std::move(col));
  }

  if (o.platform.enabled) {
    const auto& p = o.platform;
    auto box = std::make_unique<btBoxShape>(bt(p.half_extents));
    auto obj = std::make_unique<btCollisionObject>();
    obj->setCollisionShape(box.get());
    btTransform tr = btTransform::getIdentity();
    tr.setOrigin(bt(Vec3(p.top_center - Vec3(0, 0, p.half_extents.z()))));
    obj->setWorldTransform(tr);
    obj->setCollisionFlags(obj->getCollisionFlags() | btCollisionObject::CF_STATIC_OBJECT);
    obj->setContactStiffnessAndDamping(p.stiffness, p.damping);  // eq. 40
    obj->setFriction(p.friction);
    obj->setRestitution(0.0);
    w.addCollisionObject(obj.get(), kGroupEnv, kGroupRobot);
    bt_->shapes.push_back(std::move(box));
    bt_->platform = std::move(obj);
  }

  // Impactors (issue 12): dynamic spheres without gravity, parked far away until their
  // scripted path starts (guide_impactors).
  for (const Impactor& im : o.impactors) {
    if (im.link < 1 || im.link > kJoints || !(im.mass > 0) || !(im.radius > 0) ||
        !(im.speed > 0) || !(im.direction.norm() > 0) || !(im.stiffness > 0) || im.damping < 0)
      throw std::invalid_argument("plant: invalid impactor");
    auto sphere = std::make_unique<btSphereShape>(im.radius);
    btVector3 inertia(0, 0, 0);
    sphere->calculateLocalInertia(im.mass, inertia);
    btRigidBody::btRigidBodyConstructionInfo info(im.mass, nullptr, sphere.get(), inertia);
    auto body = std::make_unique<btRigidBody>(info);
    body->setFlags(body->getFlags() | BT_DISABLE_WORLD_GRAVITY);
    body->setDamping(0.0, 0.0);
    body->setContactStiffnessAndDamping(im.stiffness, im.damping);
    body->setFriction(0.5);
    body->setRestitution(0.0);
    body->setActivationState(DISABLE_DEACTIVATION);
    w.addRigidBody(body.get(), kGroupEnv, kGroupRobot);
    body->setGravity(btVector3(0, 0, 0));
    bt_->shapes.push_back(std::move(sphere));
    bt_->impactors.push_back(std::move(body));
  }

  // Unmodelled Coulomb friction as a velocity motor with target 0 and an impulse bound
  // fc dt: implicit, so it sticks without chattering even on the light wrist joints.
  for (int k = 0; k < kJoints; ++k) {
    const double fc = o.mismatch.coulomb[k];
    if (fc > 0) {
      auto m = std::make_unique<btMultiBodyJointMotor>(&mb, k, 0.0, fc * o.dt);
      w.addMultiBodyConstraint(m.get());
      bt_->motors.push_back(std::move(m));
    }
  }
  reset(Vec7::Zero(), Vec7::Zero());
}

Plant::~Plant() = default;

void Plant::reset(const Vec7& q, const Vec7& qd) {
  btMultiBody& mb = *bt_->mb;
  for (int i = 0; i < kJoints; ++i) {
    mb.setJointPos(i, q[i]);
    mb.setJointVel(i, qd[i]);
  }
  bt_->sync();
  time_ = 0;
  qdd_.setZero();
  tau_friction_.setZero();
  tau_ext_pushes_.setZero();
  tau_other_contacts_.setZero();
  contact_force_.setZero();
  impact_force_on_tool_.setZero();
  history_size_ = 0;
  history_next_ = 0;
  next_glitch_ = 0;
  inverse_inertia_diagonal_.setZero();
  if ((opt_.mismatch.viscous.array() > 0).any()) update_inverse_inertia_diagonal(true);
  impacts_.assign(opt_.impactors.size(), ImpactTruth{});
  drive_origin_.assign(opt_.impactors.size(), Vec3::Zero());
  tau_ext_impacts_.setZero();
  guide_impactors();
}

Vec3 Plant::impactor_position(std::size_t i) const {
  return eig(bt_->impactors.at(i)->getWorldTransform().getOrigin());
}

// The scripted path of every impactor without contact so far (Impactor): parked 100 m
// below before time - lead, then on the line through the moving target point. A pushing
// impactor after its first contact: driven on from where it touched, then held.
void Plant::guide_impactors() {
  for (std::size_t i = 0; i < opt_.impactors.size(); ++i) {
    const Impactor& im = opt_.impactors[i];
    btRigidBody& b = *bt_->impactors[i];
    btTransform tr = btTransform::getIdentity();
    Vec3 v = Vec3::Zero();
    const double to_go = im.time - time_;
    if (impacts_[i].first_time >= 0) {
      const double since = time_ - impacts_[i].first_time;
      if (!(im.push_time > 0) || since > im.push_time + im.hold_time) continue;  // free
      const Vec3 d = im.direction.normalized();
      tr.setOrigin(bt(Vec3(drive_origin_[i] + d * im.speed * std::min(since, im.push_time))));
      if (since < im.push_time) v = im.speed * d;
    } else if (to_go > im.lead) {
      tr.setOrigin(btVector3(0, 0, -100.0 - 10.0 * static_cast<double>(i)));
    } else if (to_go > 0) {
      const Vec3 d = im.direction.normalized();
      const Pose f = frame(im.link);
      const Vec3 target = f.R * im.point + f.p;
      const Vec3 v_target = point_jacobian(im.link, im.point).topRows<3>() * qd();
      tr.setOrigin(bt(Vec3(target - d * (im.radius + im.speed * to_go))));
      v = im.speed * d + v_target;
    } else {
      continue;  // the path's end without contact: free from here on
    }
    b.setWorldTransform(tr);
    b.setInterpolationWorldTransform(tr);
    b.setLinearVelocity(bt(v));
    b.setInterpolationLinearVelocity(bt(v));
    b.setAngularVelocity(btVector3(0, 0, 0));
  }
}

Vec7 Plant::q() const {
  Vec7 v;
  for (int i = 0; i < kJoints; ++i) v[i] = bt_->mb->getJointPos(i);
  return v;
}
Vec7 Plant::qd() const {
  Vec7 v;
  for (int i = 0; i < kJoints; ++i) v[i] = bt_->mb->getJointVel(i);
  return v;
}

Pose Plant::frame(int i) const {
  Pose f;
  if (i <= 0) return f;
  const int k = i - 1;
  const btMultiBody& mb = *bt_->mb;
  const Mat3 Rb = eig(mb.localFrameToWorld(k, btMatrix3x3::getIdentity()));
  const Vec3 com = eig(mb.localPosToWorld(k, btVector3(0, 0, 0)));
  const std::size_t ks = static_cast<std::size_t>(k);
  f.R = Rb * principal_[ks].transpose();
  f.p = com - f.R * desc_.links[ks].com;
  return f;
}

Vec3 Plant::tool_tip() const {
  const Pose f = frame(7);
  return f.R * desc_.tool_tip_in_flange + f.p;
}

Mat67 Plant::point_jacobian(int link, const Vec3& point_in_dh) const {
  const Pose f = frame(link);
  const Vec3 p = f.R * point_in_dh + f.p;
  const btMultiBody& mb = *bt_->mb;
  Mat67 J = Mat67::Zero();
  for (int j = 0; j < link; ++j) {
    // Bullet's m_dVector is the pivot-to-COM offset in the link frame.
    const Vec3 axis = eig(mb.localDirToWorld(j, mb.getLink(j).getAxisTop(0)));
    const Vec3 pivot = eig(mb.localPosToWorld(j, -mb.getLink(j).m_dVector));
    J.block<3, 1>(0, j) = axis.cross(p - pivot);
    J.block<3, 1>(3, j) = axis;
  }
  return J;
}

double Plant::penetration() const {
  if (!opt_.platform.enabled) return 0.0;
  const Pose f = frame(7);
  const Vec3 c = f.R * (desc_.tool_tip_in_flange - opt_.tool_radius * Vec3::UnitZ()) + f.p;
  return opt_.platform.top_center.z() - (c.z() - opt_.tool_radius);
}

int Plant::num_multibody_constraints() const { return bt_->world.getNumMultiBodyConstraints(); }
int Plant::num_coulomb_motors() const { return static_cast<int>(bt_->motors.size()); }
double Plant::link_mass(int link) const { return bt_->mb->getLinkMass(link - 1); }
Vec3 Plant::link_com(int link) const { return eig(bt_->mb->localPosToWorld(link - 1, btVector3(0, 0, 0))); }
Mat3 Plant::link_inertia_world(int link) const {
  const Mat3 Rb = eig(bt_->mb->localFrameToWorld(link - 1, btMatrix3x3::getIdentity()));
  const Vec3 I = eig(bt_->mb->getLinkInertia(link - 1));
  return Rb * I.asDiagonal() * Rb.transpose();
}
double Plant::linear_damping() const { return bt_->mb->getLinearDamping(); }
double Plant::max_joint_velocity() const { return bt_->mb->getMaxCoordinateVelocity(); }
double Plant::angular_damping() const { return bt_->mb->getAngularDamping(); }
bool Plant::gyro_term() const { return bt_->mb->getUseGyroTerm(); }

void Plant::step(const Vec7& tau_cmd) {
  btMultiBody& mb = *bt_->mb;
  const Vec7 qd0 = qd();
  // Viscous friction, implicit per joint: -b qd_end with qd_end = qd0 - dt (M^-1)_jj b qd_end,
  // i.e. -b qd0 / (1 + b dt (M^-1)_jj) with Bullet's own M^-1 of the last step. Stable for
  // every b >= 0 (an explicit -b qd0 diverges once b dt (M^-1)_jj > 2, e.g. b > 0.38 N m s
  // on joint 7); equal to it while b dt (M^-1)_jj << 1.
  Vec7 tau = tau_cmd;
  for (int i = 0; i < kJoints; ++i) {
    const double b = opt_.mismatch.viscous[i];
    tau_friction_[i] = -b * qd0[i] / (1.0 + b * opt_.dt * inverse_inertia_diagonal_[i]);
  }
  tau += tau_friction_;
  for (int i = 0; i < kJoints; ++i) mb.addJointTorque(i, tau[i]);

  tau_ext_pushes_.setZero();
  for (const Push& p : pushes_) {
    const double s = p.scale(time_);
    if (s <= 0) continue;
    const Vec3 F = s * p.force;
    const Pose f = frame(p.link);
    const Vec3 c = f.R * p.point + f.p;
    const Vec3 com = link_com(p.link);
    mb.addLinkForce(p.link - 1, bt(F));
    mb.addLinkTorque(p.link - 1, bt(Vec3((c - com).cross(F))));
    tau_ext_pushes_ -= point_jacobian(p.link, p.point).topRows<3>().transpose() * F;  // eq. 1 sign
  }

  guide_impactors();
  bt_->world.stepSimulation(opt_.dt, 0, opt_.dt);
  time_ += opt_.dt;
  qdd_ = (qd() - qd0) / opt_.dt;
  if ((opt_.mismatch.viscous.array() > 0).any()) update_inverse_inertia_diagonal(false);
  for (const auto& m : bt_->motors) {
    const int link = m->getLinkA();
    tau_friction_[link] += m->getAppliedImpulse(0) / opt_.dt;
  }
  read_contacts();
}

// (M^-1)_jj from Bullet's articulated-body algorithm: the joint acceleration response to a
// unit joint torque. After a step the algorithm's factors are those of that step; at
// reset() (recompute) one pass at dt = 0 forms them without moving the arm.
void Plant::update_inverse_inertia_diagonal(bool recompute) {
  btMultiBody& mb = *bt_->mb;
  btAlignedObjectArray<btScalar> scratch_r;
  btAlignedObjectArray<btVector3> scratch_v;
  if (recompute) {
    btAlignedObjectArray<btMatrix3x3> scratch_m;
    mb.clearForcesAndTorques();
    mb.computeAccelerationsArticulatedBodyAlgorithmMultiDof(0.0, scratch_r, scratch_v, scratch_m,
                                                            false, false, false);
  }
  constexpr int kDofs = 6 + kJoints;  // base torque, base force, joint torques
  for (int j = 0; j < kJoints; ++j) {
    btScalar force[kDofs] = {};
    btScalar acc[kDofs] = {};
    force[6 + j] = 1.0;
    mb.calcAccelerationDeltasMultiDof(force, acc, scratch_r, scratch_v);
    const double a = acc[6 + j];
    inverse_inertia_diagonal_[j] = std::isfinite(a) && a > 0.0 ? a : 0.0;
  }
}

void Plant::read_contacts() {
  contact_force_.setZero();
  tau_other_contacts_.setZero();
  read_impacts();
  if (!bt_->platform) return;
  btCollisionDispatcher& disp = bt_->dispatcher;
  for (int m = 0; m < disp.getNumManifolds(); ++m) {
    const btPersistentManifold* man = disp.getManifoldByIndexInternal(m);
    const btCollisionObject* a = man->getBody0();
    const btCollisionObject* b = man->getBody1();
    double sign = 1.0;  // impulse on body 0 is +n lambda (normal points from B to A)
    const btCollisionObject* robot = a;
    if (a == bt_->platform.get()) {
      robot = b;
      sign = -1.0;
    } else if (b != bt_->platform.get()) {
      continue;
    }
    const btMultiBodyLinkCollider* col = btMultiBodyLinkCollider::upcast(robot);
    if (!col) continue;
    for (int c = 0; c < man->getNumContacts(); ++c) {
      const btManifoldPoint& pt = man->getContactPoint(c);
      const btVector3 imp = pt.m_normalWorldOnB * pt.getAppliedImpulse() +
                            pt.m_lateralFrictionDir1 * pt.m_appliedImpulseLateral1 +
                            pt.m_lateralFrictionDir2 * pt.m_appliedImpulseLateral2;
      const Vec3 f = sign * eig(imp) / opt_.dt;  // on the robot
      const int link = col->m_link + 1;
      if (link == kJoints) {
        contact_force_ += f;
      } else {
        // Unintended contact of an arm link with the platform: part of tau_ext.
        const Vec3 pw = eig(sign > 0 ? pt.getPositionWorldOnA() : pt.getPositionWorldOnB());
        const Pose fr = frame(link);
        const Vec3 local = fr.R.transpose() * (pw - fr.p);
        tau_other_contacts_ -= point_jacobian(link, local).topRows<3>().transpose() * f;
      }
    }
  }
}

// Ground truth of the impactors from the contact manifolds (impulses / dt on the robot).
void Plant::read_impacts() {
  tau_ext_impacts_.setZero();
  impact_force_on_tool_.setZero();
  if (bt_->impactors.empty()) return;
  for (ImpactTruth& t : impacts_) {
    t.contact = false;
    t.link = 0;
    t.force.setZero();
    t.point.setZero();
    t.tau_ext.setZero();
  }
  std::vector<std::array<double, kJoints>> per_link(impacts_.size());
  btCollisionDispatcher& disp = bt_->dispatcher;
  for (int m = 0; m < disp.getNumManifolds(); ++m) {
    const btPersistentManifold* man = disp.getManifoldByIndexInternal(m);
    const btCollisionObject* a = man->getBody0();
    const btCollisionObject* b = man->getBody1();
    std::size_t which = impacts_.size();
    double sign = 1.0;  // impulse on body 0 is +n lambda (normal points from B to A)
    const btCollisionObject* robot = a;
    for (std::size_t i = 0; i < bt_->impactors.size(); ++i) {
      if (b == bt_->impactors[i].get()) which = i;
      if (a == bt_->impactors[i].get()) {
        which = i;
        robot = b;
        sign = -1.0;
      }
    }
    if (which == impacts_.size()) continue;
    const btMultiBodyLinkCollider* col = btMultiBodyLinkCollider::upcast(robot);
    if (!col) continue;
    ImpactTruth& t = impacts_[which];
    const int link = col->m_link + 1;
    for (int c = 0; c < man->getNumContacts(); ++c) {
      const btManifoldPoint& pt = man->getContactPoint(c);
      const btVector3 imp = pt.m_normalWorldOnB * pt.getAppliedImpulse() +
                            pt.m_lateralFrictionDir1 * pt.m_appliedImpulseLateral1 +
                            pt.m_lateralFrictionDir2 * pt.m_appliedImpulseLateral2;
      const Vec3 f = sign * eig(imp) / opt_.dt;  // on the robot
      if (f.norm() <= 0.0) continue;
      const Vec3 pw = eig(sign > 0 ? pt.getPositionWorldOnA() : pt.getPositionWorldOnB());
      const Pose fr = frame(link);
      const Vec3 local = fr.R.transpose() * (pw - fr.p);
      const Vec7 tau = -point_jacobian(link, local).topRows<3>().transpose() * f;
      t.contact = true;
      t.force += f;
      t.point += f.norm() * pw;
      t.tau_ext += tau;
      per_link[which][static_cast<std::size_t>(link - 1)] += f.norm();
      tau_ext_impacts_ += tau;
      if (link == kJoints) impact_force_on_tool_ += f;  // behind the tool's force sensor
    }
  }
  for (std::size_t i = 0; i < impacts_.size(); ++i) {
    ImpactTruth& t = impacts_[i];
    if (!t.contact) continue;
    double wsum = 0, best = 0;
    for (std::size_t k = 0; k < kJoints; ++k) {
      wsum += per_link[i][k];
      if (per_link[i][k] > best) {
        best = per_link[i][k];
        t.link = static_cast<int>(k) + 1;
      }
      if (per_link[i][k] > 0) t.links_touched |= 1 << k;
    }
    t.point /= wsum;
    if (t.first_time < 0) {
      t.first_time = time_;
      drive_origin_[i] = impactor_position(i);
      t.first_link = t.link;
      t.first_point = t.point;
      const Pose fr = frame(t.link);
      t.first_point_local = fr.R.transpose() * (t.point - fr.p);
    }
    t.last_time = time_;
    t.peak_force = std::max(t.peak_force, t.force.norm());
    t.impulse += t.force * opt_.dt;
  }
}

Measurement Plant::measure() {
  Measurement m;
  m.q = q();
  m.qd = qd();
  // The robot's force on the environment, as the tool's force sensor (between the flange
  // and the tool) sees it: every contact on link 7, the platform's and an impactor's.
  m.tip_force = -(contact_force_ + impact_force_on_tool_);
  const SensorOptions& s = opt_.sensor;
  m.tip_force += s.force_bias;
  if (s.encoder_counts_per_rev > 0) {
    const double res = 2.0 * std::numbers::pi / s.encoder_counts_per_rev;
    for (int i = 0; i < kJoints; ++i) m.q[i] = std::round(m.q[i] / res) * res;
  }
  std::normal_distribution<double> n(0.0, 1.0);
  if (s.q_noise > 0)
    for (int i = 0; i < kJoints; ++i) m.q[i] += s.q_noise * n(rng_);
  if (s.qd_noise > 0)
    for (int i = 0; i < kJoints; ++i) m.qd[i] += s.qd_noise * n(rng_);
  if (s.force_noise > 0)
    for (int i = 0; i < 3; ++i) m.tip_force[i] += s.force_noise * n(rng_);
  // One-sample glitches: the first reading at or after their time (half a step early, so
  // rounding of the plant's time does not move a glitch to the next sample).
  while (next_glitch_ < s.glitches.size() &&
         s.glitches[next_glitch_].time <= time_ + 0.5 * opt_.dt) {
    const SensorGlitch& g = s.glitches[next_glitch_++];
    (g.velocity ? m.qd : m.q)[g.joint - 1] += g.size;
  }
  if (s.delay_cycles <= 0) return m;
  // Until the buffer is full, the oldest reading there is (the start state).
  const int slots = s.delay_cycles + 1;
  history_[static_cast<std::size_t>(history_next_)] = m;
  history_next_ = (history_next_ + 1) % slots;
  if (history_size_ < slots) ++history_size_;
  const int oldest = history_size_ < slots ? 0 : history_next_;
  return history_[static_cast<std::size_t>(oldest)];
}

}  // namespace lwrctl::sim
