#include "usard/daemon/app.hpp"

int main(int argc, char** argv) {
  return usard::daemon::runUsard(argc, argv);
}
