// Two-sphere (2SP) light-field model: see two_sphere.h.
namespace lf::model {}
