// Opens TIFFs with ImageJ's own reader (ij.io.Opener, as Fiji does) and prints
// what ImageJ sees, for scripts/tiff_export_check.py --imagej: per file one
// line `file PATH unit U pixel_width W pixel_height H width N height M
// bit_depth B`, then one line per image row with its values (Float.toString,
// which round-trips a float32 exactly; NaN as NaN).  Runs headless as a
// single-file source program:
//   java -Djava.awt.headless=true -cp /usr/share/java/ij.jar ImageJProbe.java A.tif [B.tif ...]
import ij.ImagePlus;
import ij.io.Opener;
import ij.measure.Calibration;
import ij.process.ImageProcessor;

public class ImageJProbe {
  public static void main(String[] args) {
    for (String path : args) {
      ImagePlus imp = new Opener().openImage(path);
      if (imp == null) {
        System.err.println("ImageJProbe: ImageJ cannot open " + path);
        System.exit(1);
      }
      Calibration c = imp.getCalibration();
      System.out.println("file " + path + " unit " + c.getUnit() + " pixel_width " + c.pixelWidth + " pixel_height "
                         + c.pixelHeight + " width " + imp.getWidth() + " height " + imp.getHeight() + " bit_depth "
                         + imp.getBitDepth());
      ImageProcessor ip = imp.getProcessor();
      StringBuilder row = new StringBuilder();
      for (int y = 0; y < imp.getHeight(); ++y) {
        row.setLength(0);
        for (int x = 0; x < imp.getWidth(); ++x) {
          if (x > 0) row.append(' ');
          row.append(Float.toString(ip.getPixelValue(x, y)));
        }
        System.out.println(row);
      }
    }
  }
}
