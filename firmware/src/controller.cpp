// The paper's three task stacks, compiled once into lwrctl_firmware (the header
// declares them extern).
#include "lwrctl/firmware/controller.hpp"

namespace lwrctl::firmware {

template class Controller<CaseI>;
template class Controller<CaseII>;
template class Controller<CaseIII>;

}  // namespace lwrctl::firmware
