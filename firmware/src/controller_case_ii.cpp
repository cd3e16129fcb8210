// Controller<CaseII> and its projection chain compiled once into lwrctl_firmware (the headers
// declare them extern; one translation unit per case so that they build in parallel).
#include "lwrctl/firmware/controller.hpp"

namespace lwrctl::firmware {

template class Controller<CaseII>;
template void project<CaseII>(const BasisConfig<CaseII::kMainLevels>&, const DlsConfig&,
                              Projection<CaseII>&, ChainOutputs) noexcept;

}  // namespace lwrctl::firmware
