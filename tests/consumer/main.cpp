// The README's ten-line consumer: prints the control at one state.
#include <cstdio>
#include <flatmpc/flatmpc.hpp>

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  auto ctl = flatmpc::Controller::open(argv[1]);
  if (!ctl) return std::fprintf(stderr, "%s\n", ctl.error().message.c_str()), 1;
  flatmpc::StateVector x;
  x << 0.5, -0.3, 0.2, 0, 0, 0;
  flatmpc::Control c;
  if (ctl.value().evaluate(x, 0.0, &c) != flatmpc::EvalStatus::kOk) return 1;
  std::printf("region %d thrust %.9f roll %.9f pitch %.9f\n", c.region, c.u.thrust, c.u.roll,
              c.u.pitch);
}
