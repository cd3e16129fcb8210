// Force-included into every C++ file of the aarch64-linux build (aarch64-linux-gnu.cmake).
//
// The board must compute the same IEEE-754 operations as the host's x86-64 build, which
// has no fused multiply-add (baseline x86-64: SSE2): then the aarch64 lwrctl-board and the
// x86-64 one give the plant the same torques bit for bit (vcan.board_aarch64_matches_x86)
// and the fixed-input replay matches the host's exactly (docs/boards.md "Tolerance").
// -ffp-contract=off stops GCC from fusing a*b + c of its own, but Eigen 3.4's NEON code
// calls the fused intrinsics by name, which no compiler option unfuses:
//  - pmadd<Packet2d> (Eigen/src/Core/arch/NEON/PacketMath.h, under __ARM_FEATURE_FMA):
//    vfmaq_f64, in every vectorized product and reduction of doubles;
//  - gebp_traits<double, double, ..., NEON>::madd (arch/NEON/GeneralBlockPanelKernel.h,
//    unconditional): vfmaq_n_f64 and vfmaq_laneq_f64, in the matrix-matrix kernel that
//    fixed-size products with rows + cols + depth >= 20 take (7x7 by 7x7, 6x7 by 7x7).
// Here the three become a multiply, rounded, then an add, rounded: what Eigen's SSE2
// pmadd (padd(pmul(a, b), c)) does on the host. The blocking of the kernel (mr = 3
// packets, nr = 4) and the packet size (2 doubles) are the same on both targets, so the
// order of the operations is too. Only the double variants: the firmware has no float
// arithmetic in Eigen.
#ifndef LWRCTL_AARCH64_UNFUSED_NEON_H
#define LWRCTL_AARCH64_UNFUSED_NEON_H

#include <arm_neon.h>

#define vfmaq_f64(a, b, c) vaddq_f64((a), vmulq_f64((b), (c)))
#define vfmaq_n_f64(a, b, c) vaddq_f64((a), vmulq_n_f64((b), (c)))
#define vfmaq_laneq_f64(a, b, c, lane) vaddq_f64((a), vmulq_laneq_f64((b), (c), (lane)))

#endif
