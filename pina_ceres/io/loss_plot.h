// Loss curves of a fit as a PNG (losses.png beside the tools' losses.csv):
// the series of a losses.csv (ReadLossesCsv), and their plot over time (x:
// seconds, y: log10 of the loss) with axes, tick labels and a legend, so that
// a user can see whether a fit has converged.
#ifndef PINA_CERES_IO_LOSS_PLOT_H_
#define PINA_CERES_IO_LOSS_PLOT_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "pina_ceres/io/image_io.h"

namespace pina {

struct LossPoint {
  double seconds = 0.0;
  double value = 0.0;
};

// One curve: a stage's loss (or one of its terms) over time.
struct LossSeries {
  std::string name;
  std::vector<LossPoint> points;
};

// The series of a losses.csv as pina_fit and pina_pretrain write it: a header
// naming the columns, then one row per solver iteration. The columns `stage`,
// `seconds` and `loss` are required; `round`, `iteration` and `gradient_norm`
// are bookkeeping; any other column is a per-term loss. Each stage's `loss`
// is a series named after the stage, each term column a series "STAGE TERM"
// (rows that leave a term's field empty have no point of it); series in the
// order they first appear. Values are kept as written (the plot skips those
// it cannot show). Throws InputError naming `source` (a file name, for the
// message) and the line on a missing column, a row with another number of
// fields than the header or a field that is not a number.
std::vector<LossSeries> ParseLossesCsv(const std::string& text,
                                       const std::string& source);
// ParseLossesCsv of a file's contents; throws InputError when it cannot be
// read.
std::vector<LossSeries> ReadLossesCsv(const std::string& path);

struct LossPlotOptions {
  int width = 800;   // Pixels, at least 240.
  int height = 480;  // Pixels, at least 160.
};

// Colour (RGB) of the series at `index` in the plot: a palette of distinct
// colours (none grey), repeated after its end.
std::array<uint8_t, 3> LossPlotColor(int index);

// The series' curves on a white RGB image of options' size: x the seconds,
// y log10 of the value (tick labels show the values), each series a polyline
// in LossPlotColor(its index) through its points in time order, the legend
// (colour and name) right of the plot area. Points with a non-finite time
// and values that are non-positive or non-finite are skipped; without any
// point left the image has the axes and the text "no data". Deterministic.
// CHECK-fails on a size below the minimum.
Image<uint8_t> RenderLossPlot(const std::vector<LossSeries>& series,
                              const LossPlotOptions& options);

// RenderLossPlot written as a PNG (atomically).
void WriteLossPlot(const std::string& path,
                   const std::vector<LossSeries>& series,
                   const LossPlotOptions& options);

}  // namespace pina

#endif  // PINA_CERES_IO_LOSS_PLOT_H_
