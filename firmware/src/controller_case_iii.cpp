// Controller<CaseIII> compiled once into lwrctl_firmware (the header declares the
// three paper cases extern; one translation unit each so they build in parallel).
#include "lwrctl/firmware/controller.hpp"

namespace lwrctl::firmware {

template class Controller<CaseIII>;

}  // namespace lwrctl::firmware
