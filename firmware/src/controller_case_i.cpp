// Controller<CaseI> and its projection chain compiled once into lwrctl_firmware (the headers
// declare them extern; one translation unit per case so that they build in parallel).
#include "lwrctl/firmware/controller.hpp"

namespace lwrctl::firmware {

template class Controller<CaseI>;
template void project<CaseI>(const BasisConfig<CaseI::kMainLevels>&, const DlsConfig&,
                             Projection<CaseI>&, ChainOutputs) noexcept;

}  // namespace lwrctl::firmware
