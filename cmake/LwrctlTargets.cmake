# Compile settings shared by every project target. Debian's headers (Eigen,
# Bullet, KDL, GoogleTest) come in through imported targets or SYSTEM include
# directories, so the warnings below apply to project code only.

# -Wall -Wextra -Wconversion -Werror on project code (DEVELOPERS.md convention 9).
function(lwrctl_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wconversion -Wsign-conversion
                                           -Wshadow -Wnon-virtual-dtor -Werror)
endfunction()

# Targets that run on the control board: model/, firmware/ and the hal core.
# No exceptions, no RTTI (convention 4).
function(lwrctl_embedded target)
  lwrctl_warnings(${target})
  target_compile_options(${target} PRIVATE -fno-exceptions -fno-rtti)
endfunction()
