#pragma once

// The Lepton's two transports: libuvc (on libusb; it detaches uvcvideo and
// talks to the PureThermal board directly, extension-unit controls
// included) and, as a fallback, the kernel's uvcvideo through OpenCV's
// V4L2 backend (frames only).

#include <memory>
#include <string>

#include "usard/drivers/lepton/lepton_camera.hpp"
#include "usard/hal/clock.hpp"

namespace usard::drivers::lepton {

/// `serial`: the board's USB serial number, or empty for the first
/// PureThermal (1e4e:0100) found.
std::unique_ptr<LeptonSource> makeLibuvcSource(std::string serial, const hal::Clock& clock);

/// `device`: a V4L2 node, e.g. /dev/v4l/by-id/usb-GroupGets_PureThermal...-video-index0.
std::unique_ptr<LeptonSource> makeV4l2Source(std::string device, const hal::Clock& clock);

}  // namespace usard::drivers::lepton
