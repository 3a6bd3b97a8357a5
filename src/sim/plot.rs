pub struct PlotData;
