// lwrctl-sim: scenario runner (see lwrctl-sim --help).
#include "lwrctl/sim/runner.hpp"

int main(int argc, char** argv) { return lwrctl::sim::cli_main(argc, argv); }
