// Controller<CaseIII> and its projection chain compiled once into lwrctl_firmware (the headers
// declare them extern; one translation unit per case so that they build in parallel).
#include "lwrctl/firmware/controller.hpp"

namespace lwrctl::firmware {

template class Controller<CaseIII>;
template void project<CaseIII>(const BasisConfig<CaseIII::kMainLevels>&, const DlsConfig&,
                               Projection<CaseIII>&, ChainOutputs) noexcept;

}  // namespace lwrctl::firmware
